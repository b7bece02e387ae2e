# A DAgger run sized for ~40 min of one core (2026-12-22 measurements on the default corpus's first two items,
# collect.label as configured: 0.22-0.42 CPU s per label on noisy reference states, 0.47-0.52 on the student's states;
# the student's rollout 0.05-0.07 CPU s per simulated s): 24 training references (~160 s of motion), a label every
# 4 control steps (~40 per item in round 0, fewer where the student fell), rounds 0..3, ~2000-2400 CPU s in all.
#   nohup setsid nice -n 10 .venv/bin/pacerplus train dagger --config pacerplus/configs/train/dagger1.yaml --out runs/dagger1 > runs/dagger1.log 2>&1 &
dagger:
  items: 24
  held_out: 10
  rounds: 3
  every: 4
  fit: {hidden: [256, 256, 256], epochs: 40}   # as the shipped BC model (configs/train/policy-bc1.yaml)
