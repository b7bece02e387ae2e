# pacerplus pipeline configuration: every knob, with its default.
# A user config (--config FILE) is merged over this file; both are validated against
# data_schemas/config.schema.json (unknown keys and wrong types are errors).
# Each top-level section belongs to one stage; its schema is data_schemas/config/<section>.schema.json.

run:
  seed: 0              # seed for every random choice in the pipeline
  threads: 2           # CPU threads a single job may use (onnxruntime, MuJoCo rollouts)
  pedestrians: []      # restrict to these pedestrian ids (empty = all pedestrians)

ingest:
  min_track_frames: 5  # drop pedestrian tracks seen in fewer log frames than this

terrain:
  cell_size: 0.05      # heightfield cell size (m)

keypoints:
  model: blazepose_full   # keypoint model preset (see models/NOTICE)

pose3d:
  smoothing: 1.0       # temporal smoothing strength of the fitted joint rotations

masks:
  threshold: 0.5       # per-joint confidence above which a joint is trusted

simulate:
  controller: samcon   # controller name

evaluate:
  baselines: [kinematic, interpolated, physics_full, physics_masked]  # rows of the main table

report:
  video: true          # render the side-by-side MP4 per pedestrian
