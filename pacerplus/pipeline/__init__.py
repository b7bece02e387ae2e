"""The frame shared by every stage: CLI, config, artefacts, skeleton, geometry, Waymo I/O."""
