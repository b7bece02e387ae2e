# The 2D -> 3D pose lifter (issue 28 item 5; docs/lifter.md). `pacerplus train lifter` reads this file;
# a user file (--config) is merged over it and the result is validated against
# data_schemas/train_lifter.schema.json. Every default of the lifter's training lives here; this file
# as it is trains the shipped pacerplus/models/lifter/lifter.onnx (its MODEL_CARD.md).
seed: 0                        # initial weights and every training batch: batch s is drawn from (seed, s) alone
window: 9                      # frames per input window at 10 Hz (odd; the centre frame is predicted)
motions:
  clips: 320                   # training motions: items 0..clips-1 of the policy corpus (seed `seed`), ~7 s each
  seed: 0
  held_out: 32                 # held-out motions: items of the corpus with seed held_out_seed (never trained on)
  held_out_seed: 1000
  corpus: {perceived: 0.0}     # overrides merged over configs/train/default.yaml's collect.corpus (the motion mix)
  body_scale: [0.85, 1.12]     # whole-skeleton scale per window (uniform)
  bone_jitter: 0.06            # per-bone length factor 1 +- this (uniform, left and right alike)
  marker_jitter: 0.02          # m, std of a fixed per-window offset of each 2D keypoint's 3D point (keypoint definitions differ)
camera:
  distance: [4.0, 40.0]        # m, horizontal camera-person distance (log-uniform)
  height: [1.0, 3.0]           # m above the person's ground
  pitch: [-8.0, 8.0]           # degrees, camera pitch (positive: down)
  roll: 2.0                    # degrees, |roll| at most
  hfov: [40.0, 110.0]          # degrees, horizontal field of view
  width: [640, 1920]           # px, image width
  aspect: [0.5, 0.8]           # image height / width
  principal_jitter: 0.03       # principal point off the image centre, share of the size (std)
  speed: [0.0, 3.0]            # m/s, camera translation during the window (uniform; vehicle motion)
  min_box_height: 24.0         # px: frames with a smaller person box are unseen (keypoints.min_box_height)
  across: 0.85                 # the centre frame's pelvis lands uniformly within this share of the half-width off the image centre
keypoints:
  noise: [0.004, 0.03]         # std of the 2D keypoint noise, box heights (per window, uniform)
  outliers: 0.03               # share of keypoints displaced by N(0, 0.12 box heights), at lower confidence
  box_scale: [0.95, 1.2]       # person box height / joint extent incl. head top and soles (per frame)
  box_shift: 0.03              # std of the box centre's shift, box heights
  conf_spread: [0.01, 0.15]    # visible keypoints: confidence 1 - Exp(spread) (per-window spread)
  far_side: [0.3, 1.0]         # limbs behind the body (self-occluded): confidence factor (uniform) and 1.5x noise
  drop_joint: [0.0, 0.08]      # share of keypoints occluded at random (confidence 0)
  drop_frame: [0.0, 0.15]      # share of frames unseen (confidence 0 everywhere)
  hidden_part: 0.4             # share of windows with a body part (legs, lower body, an arm, the head) hidden for a while
  hidden_guess: 0.5            # hidden keypoints: share given as a low-confidence guess (U(0, 0.5), 0.1 box heights off) rather than confidence 0
  box_clip: false              # person boxes clipped at the image border (as the log's label boxes are); tried: no gain (docs/lifter.md)
  bad_frame: [0.0, 0.0]        # share of frames where the keypoint model fails: confidences x U(0, 0.3), 0.15 box heights off; tried [0, 0.1] with box_clip: no gain
net:
  hidden: 384                  # width of the residual MLP over the flattened window
  blocks: 2                    # residual blocks (two linear layers each)
  dropout: 0.1
train:
  steps: 8000                  # optimiser steps (batches): ~0.1 CPU s each (batch 256, one thread)
  batch_size: 256
  lr: 1.0e-3                   # Adam step size at the first step ...
  lr_final: 2.0e-5             # ... decayed exponentially to this at the last
  weight_decay: 0.0
  threads: 1                   # torch CPU threads
  checkpoint_every: 250        # steps between checkpoints (a killed run resumes from the last)
  eval_every: 1000             # steps between held-out evaluations (curves.csv)
  eval_windows: 2048           # held-out windows per evaluation (fixed: drawn from held_out_seed)
loss:
  position: 1.0                # mean joint position error (m), root-relative, camera (model) frame
  rotation: 0.5                # mean squared error of the rotation matrices (24 joints)
  fk: 0.5                      # joint position error of the FK of the predicted rotations (mean skeleton) vs the true ones'
