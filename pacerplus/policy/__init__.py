"""Training the tracking policy (issue 24): the reference corpus, the teacher dataset, behaviour
cloning, DAgger and the ONNX export. What the simulate stage runs (the observation and action
layout, the controller, the ONNX runtime) lives below, in `pacerplus.stages.simulate.policy`.

Modules, one job each:
- `corpus`: the training references (procedural specs, shipped clips, perceived-style
  corruption, random masks and windows), each item rebuilt from its seed and id;
- `teacher`: the beam-search teacher and `Labeller.label(state, frame)`, the relabelling DAgger uses;
- `collect`: the dataset collector behind `pacerplus train collect`;
- `dagger`: `pacerplus train dagger` (labels on reference states, then on the student's);
- `shards`: shard I/O (one atomic .npz per corpus item) and a data folder's config pin;
- `dataset`: shard rows -> (observation, action) training rows;
- `fitdata`: shard rows cached per shard (keyed by the shard's bytes and the layout), the held-out split;
- `net`: the torch MLP (normaliser and action scale as buffers); `fit`: behaviour cloning (`train fit`);
- `export`: the ONNX export (`train export`).

Format and layout: docs/stages/policy.md. Depends on the core and `pacerplus.stages.simulate`; only
the CLI imports it.
"""
