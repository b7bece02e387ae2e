"""The tracking policy (issue 24): observations, actions, the reference corpus and the teacher dataset.

Modules, one job each:
- `observations`: the policy's observation (heading-frame humanoid state, future root points,
  masked reference, local height map, reference foot contacts) as vectorised numpy, with its
  fixed layout (`LAYOUT`, `SLICES`, `OBS_DIM`) and the `ObsNormalizer` stored with a model;
- `actions`: action = PD-target offsets around the nominal targets (reference hinge angles plus
  the velocity lead), to and from ctrl;
- `corpus`: the training references (procedural specs, shipped clips, perceived-style
  corruption, random masks and windows), each item rebuilt from its seed and id;
- `teacher`: the beam-search teacher and `Labeller.label(state, frame)`, the relabelling DAgger uses;
- `collect`: the dataset collector behind `pacerplus train collect`;
- `shards`: shard I/O (one atomic .npz per corpus item);
- `dataset`: shard rows -> (observation, action) training rows;
- `controller`: `PolicyController`, a network behind the simulate stage's `Controller` interface;
- `fitdata`: shard rows cached per shard (keyed by the shard's bytes and the layout), the held-out split;
- `net`: the torch MLP (normaliser and action scale as buffers); `fit`: behaviour cloning (`train fit`);
- `export`: the ONNX export (`train export`); `runtime`: `OnnxPolicy`, the model run by onnxruntime.

Format and layout: docs/stages/policy.md.

Depends on `pacerplus.pipeline` and `pacerplus.stages.simulate`; the CLI imports it, and the simulate
stage imports `controller` and `runtime` (never torch) only when `simulate.controller` is `policy`.
"""
