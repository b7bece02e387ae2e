# Smoke run of `pacerplus train lifter` (seconds, for tests): merged over lifter.yaml.
window: 5
motions: {clips: 3, held_out: 1}
net: {hidden: 32, blocks: 1, dropout: 0.0}
train: {steps: 60, batch_size: 64, lr: 3.0e-3, lr_final: 1.0e-3, checkpoint_every: 20, eval_every: 30, eval_windows: 128}
