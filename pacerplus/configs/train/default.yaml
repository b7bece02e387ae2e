# Training the tracking policy (issue 24). Every `pacerplus train` sub-command reads this file; a
# user file (--config) is merged over it and the result is validated against
# data_schemas/train.schema.json. Sections: collect (the teacher dataset), fit (behaviour cloning), dagger
# (DAgger rounds: `pacerplus train dagger`).
collect:
  seed: 0                      # corpus seed: item i is rebuilt from (seed, i) alone, so ids are stable and --items grows the set
  items: 160                   # corpus items (one shard each, ~7 s of motion on average): ~1140 s of motion, ~4-5 CPU h at the costs of the first 8 items (2026-12-19: clean path 12.7 CPU s per simulated s, 4.2-27.7; branches 2.9, 0.24 CPU s per labelled state); grow with --items
  simulate: {}                 # overrides merged over configs/default.yaml's `simulate` section: the teacher is the product's search by default
  corpus:
    duration: [4.0, 10.0]      # s, length of each item's time window (uniform)
    preroll: [0.0, 2.0]        # s of generated motion dropped before the window (random gait phase at the start)
    sources: {procedural: 0.85, shipped: 0.15}  # procedural generator over random specs | the DeepMimic clips under data/motions
    speeds:                    # procedural cruise speed (m/s): share of items per band [weight, low, high]
      standing: [0.08, 0.0, 0.0]
      slow: [0.17, 0.3, 0.9]
      walk: [0.45, 0.9, 1.8]
      brisk: [0.15, 1.8, 2.3]
      run: [0.15, 2.3, 3.0]
    start_from_rest: 0.2       # share of moving items that start standing (speed 0 at the first frame)
    stop: 0.25                 # share of moving items with a stop (0.5-2.5 s) inside the window
    turns: [0.45, 0.25]        # share of flat-ground paths with one, and with two, turns (15-120 degrees each)
    gesture: 0.3               # share of items with a gesture (wave, phone, point, carry, pockets, look around); standing items 0.7
    terrain: {flat: 0.6, curb: 0.2, ramp: 0.2}  # curb 5-15 cm up (half of them down again); ramp 1:20-1:12 up and down, 5 cm cells
    perceived: 0.3             # share of items with perceived-style corruption: root jitter and drift, joint noise, a tilted pelvis, legs (and arms) wrong where the mask hides them
    masks: {all: 0.35, legs_hidden: 0.2, lower_hidden: 0.1, arm_hidden: 0.1, parts: 0.15, whole_hidden: 0.1}  # random mask kinds; hidden windows 0.5-4 s (whole body: 0.3-1.5 s)
  branches:                    # DART-style recoveries: noisy branches off the clean path, each state labelled by a short search
    every: 10                  # control steps between branch starts along the clean path (0 = no branches): 3 branches per simulated s
    length: 4                  # noisy control steps per branch (each reached state is labelled)
    sigma: 0.05                # std of the Gaussian noise added to the label's PD targets, all 69 hinges (rad)
    ankle_scale: 0.3           # noise multiplier of the ankle hinges (as the search samples them)
  label:                       # the short search that labels a state (Labeller.label; DAgger reuses it)
    window: 6                  # control steps searched from the state (2 segments); the label is the first step's ctrl
    beam: 2                    # beam states kept per segment
    samples: 16                # samples per beam state (the first segment starts from the one state: its choice is among these)
    lookahead_steps: null      # lookahead control steps (null = the teacher's)
fit:                           # behaviour cloning (`pacerplus train fit`): an MLP regressing the teacher's labels (actions, standardised per hinge) on the observations
  seed: 0                      # initial weights, batch order and the held-out split
  val_fraction: 0.15           # share of corpus items held out whole (by a hash of seed and id; at least one item)
  use_fallback_rows: true      # also learn from rows a fallback setting (lighter legs) searched; rows whose label search failed and fall-recovery rows are always dropped
  hidden: [512, 512, 512]      # hidden layer widths
  activation: relu             # relu | elu | tanh
  epochs: 60
  batch_size: 256
  lr: 1.0e-3                   # Adam step size at the first epoch ...
  lr_final: 1.0e-4             # ... decayed exponentially to this at the last
  weight_decay: 0.0
  threads: 1                   # torch CPU threads (one: the machine's second core stays free)
dagger:                        # `pacerplus train dagger`: round 0 labels noisy reference states, rounds 1..N the states the student visits (Labeller.label with collect.label; refits with fit + dagger.fit)
  items: 64                    # training references: corpus items 0..items-1 (collect.seed, collect.corpus), rolled out and labelled every round (~450 s of motion)
  held_out: 16                 # held-out references: items of the corpus with seed held_out_seed, never labelled (falls and tracking error only)
  held_out_seed: 1000          # corpus seed of the held-out references (ids s1000-...)
  rounds: 4                    # DAgger rounds after round 0 (a rerun with more rounds goes on from the last)
  every: 3                     # control steps between labelled states (10 labels per simulated s; ~0.24 CPU s per label with collect.label)
  first_fall_only: false       # label the student's states only up to its first fall (false: every stretch it drove, between resets)
  noise:                       # round 0: Gaussian noise on the kinematic reference state before it is labelled
    hinge: 0.03                # rad, every hinge angle
    hinge_vel: 0.3             # rad/s, every hinge rate
    root_vel: 0.1              # m/s and rad/s, the root's linear and angular velocity
  fit: {}                      # overrides of the fit section for DAgger's refits
