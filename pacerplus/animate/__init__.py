"""On-demand animation (`pacerplus animate`): a scenario spec's pedestrians, with content spliced onto body
parts, simulated on the scene's terrain. Modules: spec (the YAML), scene (flat / preset / run and the base
motions), content (splicing and the mask), runner (the command's work), video (the scene MP4)."""
