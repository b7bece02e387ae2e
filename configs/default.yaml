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
  threshold_on: 0.5          # a joint becomes trusted when its confidence reaches this
  threshold_off: 0.35        # ... and stays trusted until it drops below this (hysteresis)
  whole_body_fraction: 1.0   # frames with at least this share of trusted joints track the whole body
  min_run_frames: 5          # trusted runs shorter than this (30 Hz frames) are dropped
  fill_gap_frames: 0         # untrusted gaps shorter than this between trusted runs are filled
  edits: []                  # on-demand edits: [{part: lower|upper|left_arm|right_arm|whole|<joint>, action: force|drop, start: s, end: s}]
  edits_file: null           # optional YAML file with more edits (same form), applied after `edits`

simulate:
  controller: samcon   # controller name

evaluate:
  baselines: [kinematic, interpolated, physics_full, physics_masked]  # rows of the tables, in this order
  reference: auto      # auto (ground_truth, else lidar_hkp, else tracked) or force one of those
  contact_height: 0.02 # m: a foot point this close to the terrain (or below) is in contact (FS, Float)
  fall_height: 0.5     # m: a pelvis lower than this above the terrain counts as a fall frame

report:
  video: true          # render the side-by-side MP4 per pedestrian
