# pacerplus pipeline configuration: every knob, with its default.
# A user config (--config FILE) is merged over this file; both are validated against
# data_schemas/config.schema.json (unknown keys and wrong types are errors).
# Each top-level section belongs to one stage; its schema is data_schemas/config/<section>.schema.json.

run:
  seed: 0              # seed for every random choice in the pipeline
  threads: 2           # CPU threads a single job may use (onnxruntime, MuJoCo rollouts)
  pedestrians: []      # restrict to these pedestrian ids (empty = all pedestrians)
  contact_height: 0.02 # m: a foot this close to the terrain (or below) is down (simulate: target, slide cost; evaluate: FS, Float)

ingest:
  min_track_frames: 5  # drop pedestrian tracks seen in fewer log frames than this
  origin_shift: none   # subtracted from world positions: none (Waymo world as is) | first_pose (first ego position)
  boxes2d: auto        # 2D boxes: auto (camera_box if associated, else projected) | camera_box | projected | none
  min_box2d_px: 4.0    # projected 2D boxes narrower or shorter than this (px, clipped to the image) are dropped
  count_lidar_points: true  # decode every range image to count LiDAR points per frame (lidar.json)
  max_box_size: 3.0    # boxes with a side longer than this (m) or non-finite are implausible: dropped, counted
  max_box_range: 150.0 # ... with a centre farther than this (m, xy) from the vehicle
  max_box_speed: 12.0  # ... reached from the track's neighbouring boxes faster than this (m/s)

terrain:
  cell_size: 0.05      # heightfield cell size (m)
  corridor_radius: 3.0 # keep LiDAR returns within this xy distance (m) of any pedestrian's path
  grid_margin: 0.5     # extra border (m) of the height grid beyond the corridor's bounding box
  box_margin: 0.3      # grow labelled object boxes by this (m) per side before dropping their returns
  max_range: 75.0      # ignore returns farther than this (m, xy) from the vehicle at their frame
  max_height_from_feet: 1.0  # drop returns farther than this (m) above/below the nearest foot height; 0 = off
  voxel_size: 0.03     # voxel downsampling size (m) before ground extraction
  outlier_neighbors: 16      # statistical outlier removal: neighbours per point
  outlier_std_ratio: 3.0     # ... and the std-dev multiple beyond which a return is dropped
  normal_radius: 0.2         # normal estimation search radius (m)
  normal_max_neighbors: 30   # ... and its neighbour cap
  max_normal_tilt_deg: 35.0  # a ground return's normal is within this angle of vertical
  envelope_cell: 0.25        # cell (m) of the lower-envelope grid used to classify ground
  envelope_window: 3.0       # morphological opening window (m): wider than a car (roofs are erased)
  max_height_above_envelope: 0.35  # a ground return lies at most this high (m) above the envelope (keeps curbs)
  min_points_per_cell: 1     # ground returns a cell needs to count as observed
  denoise: true              # weighted median over each observed cell's 3 x 3 neighbourhood (keeps steps)
  fill_radius: 0.25          # gaps up to this far (m) take their neighbours' median; larger holes are interpolated
  smooth_sigma_height: 0.03  # bilateral smoothing: height scale (m); steps well above it stay sharp (0 = off)
  smooth_sigma_space: 0.1    # ... and its distance scale (m)
  foot_prior: true           # where no ground fell near a path, its box bottoms constrain the filling
  foot_prior_clearance: 0.3  # ... at path samples with no observed cell within this distance (m)
  foot_prior_median: 5       # ... after a running median over this many box bottoms (odd)
  pedestrian_check_radius: 1.5         # radius (m) around each path where ground returns are counted
  min_ground_points_per_pedestrian: 5  # fewer ground returns than this around a path is an error
  on_missing_lidar: flat     # no lidar component: flat (ground at the pedestrians' feet) | error
  fallback_size: 10.0        # border (m) around the pedestrians' paths of the flat fallback grid
  mesh_stride: 1             # terrain.ply uses every n-th grid vertex (1 = full resolution) ...
  mesh_max_vertices: 1000000 # ... or a coarser stride, so that the mesh has at most this many vertices
  png_max_side: 2048         # height.png is downscaled to at most this many pixels per side
  pedestrian_points_margin: 0.1     # pedestrian_points.npz: LiDAR returns inside each pedestrian's 3D box grown by this (m)
  pedestrian_points_clearance: 0.05 # ... and at least this high (m) above the box bottom (the ground under the feet is left out)
  max_grid_cells: 40000000   # refuse a grid of more cells than this (40e6 = 320 MB per float64 layer)

keypoints:
  model:                  # the 2D keypoint model (docs/stages/keypoints.md: how to plug another)
    kind: blazepose       # adapter: blazepose | heatmap (ViTPose/HRNet COCO-17) | simcc (RTMPose)
    path: models/blazepose_full.onnx  # .onnx file: absolute, or relative to the shipped files (pacerplus/)
    sha256: 1341aaf00e179210787e86d3e5d272d6b9e02820baa6de93522b46170e212b25  # checked at load ("" = skip)
    input_size: [256, 256]  # model input (width, height) in pixels; checked against the file
    landmarks: blazepose33  # the model's landmark set: blazepose33 | coco17
    mean: [123.675, 116.28, 103.53]  # heatmap/simcc input: (RGB - mean) / std, 0..255 scale (ImageNet)
    std: [58.395, 57.12, 57.375]     # blazepose ignores mean/std (its input is RGB / 255)
  threads: 0              # onnxruntime intra-op threads (0 = run.threads)
  batch_size: 8           # crops per onnxruntime call, for models with a dynamic batch dimension
  margin: 0.25            # crop margin: fraction of the box size added on every side
  min_box_height: 24      # skip frames whose person box is shorter than this (pixels)
  overlays: 4             # overlay PNGs written per pedestrian (evenly spaced frames)
  left_right: box_heading # box_heading: relabel left/right where the 3D box heading says they are swapped | none
  min_good_share: 0.5     # the pedestrian fails when fewer than this share of its frames with a box have a good image
  cameras: best           # best: the best-seen camera per frame | all: also every other usable camera (view_* arrays, docs/stages/keypoints.md)
  min_view_share: 0.5     # cameras=all: a non-best view is used when at least this share of its box is inside the image

pose3d:
  smoothing: 1.0       # weight of the robust (Charbonnier) penalty on joint accelerations in the IK fit (0 = none)
  iterations: 300      # Adam iterations of the whole-clip IK fit
  min_confidence: 0.05 # joints below this keypoint confidence are left out of the IK data term
  reprojection: 1.0    # weight of the IK term pulling the projected joints onto the 2D keypoints (0 = 3D only)
  heading: box         # root heading from the 3D box track (box) or from the fitted 3D keypoints (keypoints)
  threads: 1           # torch threads for the IK fit (0 = run.threads); 1 avoids thread spin on a busy machine
  target: blazepose    # the IK's 3D target: the keypoint model's joints3d (blazepose) or the lifter on the 2D keypoints (lifter; docs/lifter.md)
  lifter: models/lifter/lifter.onnx  # the lifter model (target: lifter)
  views: best          # best: the best camera's keypoints per frame | all: every view of keypoints.cameras=all (docs/stages/pose3d.md)
  lidar: 0.0           # weight of the IK term pulling the LiDAR returns on the pedestrian onto the body's capsules (0 = off)
  lidar_scale: 0.04    # m: robust (Geman-McClure) scale of that point-to-surface distance
  lidar_max_points: 64 # LiDAR returns per frame used by the fit (evenly subsampled)
  body_scale: false    # scale the skeleton to the pedestrian's height from its 3D boxes (joint_pos and meta body_scale)
  root_xy: box         # root xy: the 3D box centre (box) or the box centre plus the fitted pelvis offset (fit)
  root_z: ground       # root height: the lowest foot on the ground (ground) or the box centre plus the fitted offset (fit)
  foot_prior: 0.0      # pull of the ankle and toe rotations towards a flat foot in the IK fit (0 = off)
  box: 0.0             # with the LiDAR term: weight pulling the posed body's tight box onto the labelled 3D box (0 = off)
  lidar_confidence: 0.0          # confidence of a joint the LiDAR supports (rule in docs/stages/pose3d.md; 0 = off)
  lidar_confidence_points: 3     # ... returns it needs on the shapes meeting at the joint
  lidar_confidence_distance: 0.05  # ... within this distance (m) of their surface
  hmr:                 # optional human mesh recovery ONNX model with SMPL pose output (docs/stages/pose3d.md)
    path: ""           # .onnx file; "" = off (fit the keypoint model's 3D joints instead)
    sha256: ""         # checked at load ("" = skip)
    input_size: [224, 224]  # model input (width, height), NCHW
    mean: [123.675, 116.28, 103.53]  # input = (RGB - mean) / std, 0..255 scale
    std: [58.395, 57.12, 57.375]
    margin: 0.2        # crop margin around the person box (fraction per side)

masks:
  threshold_on: 0.5          # a joint becomes trusted when its confidence reaches this
  threshold_off: 0.35        # ... and stays trusted until it drops below this (hysteresis)
  whole_body_fraction: 1.0   # frames with at least this share of trusted joints track the whole body
  min_run_frames: 5          # trusted runs shorter than this (30 Hz frames) are dropped
  fill_gap_frames: 0         # untrusted gaps shorter than this between trusted runs are filled
  edits: []                  # on-demand edits: [{part: lower|upper|left_arm|right_arm|whole|<joint>,
                             #   action: force|drop, start: s, end: s}] (docs/stages/masks.md)
  edits_file: null           # optional YAML file with more edits (same form), applied after `edits`

simulate:
  controller: speed          # inside the search: speed (PD + pace feedback above 1.8 m/s) | pd (reference PD);
                             # policy = the learned tracker alone (docs/stages/policy.md); guarded = policy + search
  controller_params:         # each controller's parameters, by name (docs/stages/simulate.md)
    speed: {scale: 4.0, from_speed: 1.8, full_speed: 2.2, outputs: [swing_hip], position_rate: 5.0, stance_ankle_position: 0.818}
    policy: {model: models/policy/policy.onnx, threads: 1}  # ONNX file (relative: from the shipped files, pacerplus/), its threads
    guarded: {max_cost: 0.8, check_falls: true, lookahead_steps: 15, span: 3, beam: 2, samples: 8, sigma: 0.05, escalate: speed, escalate_windows: 10, escalate_lead: 0.0, escalate_fallbacks: true}  # policy + search where a window's check (cost, fall) flags it
  velocity_feedforward: true  # PD around the reference hinge rate (target += kd/kp * rate): no 0.1 s actuator lag
  trajectory_smoothing: 0.2  # s: Gaussian low-pass of the goal root xy (perceived box tracks jitter at 10 Hz); 0 = off
  target_ramp: false         # targets move on toward the next frame's within a frame (off = held for the 30 Hz frame)
  variants: [masked, full]   # masked = track mask-1 joints + trajectory, infill the rest; full = track the whole reference
  timestep: 0.016666666666666666  # physics step (s): 1/60 with discrete (implicitfast needs 1/120)
  integrator: discrete       # MuJoCo integrator: discrete | implicitfast
  gain_scale: 2.0            # multiplies the skeleton's PD gains (kp, kd) of every hinge
  armature: 0.01             # hinge armature (kg m^2) of the upper body
  leg_armature: 0.3          # hinge armature (kg m^2) of hips, knees, ankles, toes (null = armature)
  fallback:                  # settings tried in order where the main one falls (partial sections merged over this one)
    - {leg_armature: 0.01, search: {sigma: 0.15}}   # light legs, wide sampling: fewer falls, more foot sliding
  fallback_lead: 2.0         # a fallback starts this many s before the fall (null = from the last reset)
  fallback_hold: 2.0         # ... and runs this many s past it (null = to the clip end)
  contact:                   # MuJoCo contact solver (physics only, no added force)
    cone: pyramidal          # friction cone: pyramidal | elliptic
    impratio: 1.0            # frictional / normal impedance ratio (>1 = harder friction, with elliptic)
    noslip_iterations: 0     # noslip post-solver iterations (0 = off)
    foot_friction: 1.5       # sliding friction of the foot geoms (null = the body's 1.0)
  threads: 1                 # rollout threads for the search (0 = run.threads); results do not depend on it
  fall_height: 0.5           # pelvis height above the terrain below which the humanoid has fallen (m)
  reset_delay: 0.5           # after a fall, seconds under the plain controller before the reset to the reference
  search:                    # the search budget: CPU ~ beam * samples * (segment_steps + lookahead_steps)
    beam: 8                  # K states kept per 0.1 s segment
    samples: 16              # N offset samples per beam state
    segment_steps: 3         # 30 Hz control steps per segment (3 = 0.1 s)
    lookahead_steps: 15      # control steps simulated past the segment in each sample's score
    sigma: 0.05              # std of the sampled leg / torso PD-target offsets (rad)
    ankle_sigma_scale: null  # sigma multiplier of the ankle hinges (null = 0.3)
    mean_carry: 0.6          # share of the previous segment's elite mean offset used as the next sampling mean
    ramp_offsets: false      # ramp each sample's offset from its parent's over the segment (no 0.1 s torque steps)
    backtrack_cost: 2.0      # mean per-step cost above which the search goes back and retries with 2x samples
    backtrack_segments: 10   # segments to go back when the best state has fallen (10 = 1 s)
    cost_backtrack_segments: null  # ... when only the cost is above backtrack_cost (null = backtrack_segments)
    max_retries: 2           # retries from one place before the result is accepted (or a fall is recorded)
    max_backtracks_per_s: 2.0  # overall cap on backtracks per simulated second (bounds the cost)
  weights:                   # cost weights of the search score (per step)
    pose: 4.0                # root-relative position error of tracked (mask 1) joints (per m)
    infill: 0.5              # the same for infilled (mask 0) joints against the infill prior (per m)
    root_xy: 3.0             # root xy distance to the target trajectory (per m)
    root_z: 6.0              # root height above the terrain vs the reference (per m)
    upright: 4.0             # 1 - cos of the pelvis tilt vs the reference
    root_vel: 0.5            # root horizontal velocity error (per m/s)
    com: 2.0                 # centre-of-mass xy offset from the root vs the reference's (per m)
    fall: 50.0               # penalty when the pelvis is within 0.15 m of the fall height
    foot_height: 0.0         # foot (ankle, toe) height error vs the reference (per m)
    foot_slide: 30.0         # per m of foot sliding per 30 Hz step (evaluate's FS), times the target's `steady`
                             #   (0 around starts, stops, standing and where the reference's own feet skate)
    offset: 0.0              # mean squared sampled offset / sigma^2 (> 0 prefers the plain controller)

evaluate:
  baselines: [kinematic, interpolated, physics_full, physics_masked]  # rows of the tables, in this order
  reference: auto      # auto (ground_truth, else lidar_hkp, else tracked) or force one of those
  fall_height: 0.5     # m: a pelvis lower than this above the terrain counts as a fall frame

report:
  video: true          # render the side-by-side MP4 per pedestrian (camera crop | reference | simulation)
  panel_width: 240     # px, width of each of the video's three panels (even)
  panel_height: 320    # px, height of the video (even)
  max_video_seconds: 20.0  # render at most this many seconds of each pedestrian's scored frames
  camera_distance: 3.5 # m, MuJoCo camera distance from the pelvis (side view)
  crop_margin: 0.15    # camera crop: fraction of the keypoint box added on each side
  thumbnails: 6        # keypoint overlay thumbnails per pedestrian (evenly spaced)
  thumbnail_height: 140  # px, height of a thumbnail in the page
