"""The ground floor: what every stage stands on and that knows no stage (config, artefacts, names, errors, rotations, height grids, the stage context)."""
