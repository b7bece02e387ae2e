# The DAgger run behind the shipped policy (2026-12-22, after the knee-target fix f49006f): twice dagger1's
# references (48 training / 12 held out, ~320 s of motion), a label every 4 control steps, rounds 0..4.
# Measured ~1000 CPU s per round on one core (labels 0.3-0.6 CPU s each): ~85 CPU min in all. Rerun:
#   .venv/bin/pacerplus train dagger --config pacerplus/configs/train/dagger2.yaml --out runs/dagger2
dagger:
  items: 48
  held_out: 12
  rounds: 4
  every: 4
  fit: {hidden: [256, 256, 256], epochs: 40}   # as the shipped BC model (configs/train/policy-bc1.yaml)
