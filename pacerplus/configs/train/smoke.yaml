# CI smoke run of `pacerplus train collect` / `fit` / `dagger` (seconds): two short flat-ground items, a tiny search.
collect:
  items: 2
  simulate:
    fallback: []
    search: {beam: 2, samples: 4, lookahead_steps: 3, max_backtracks_per_s: 0.0}
  corpus:
    duration: [1.0, 1.0]
    preroll: [0.0, 0.5]
    sources: {procedural: 1.0, shipped: 0.0}
    terrain: {flat: 1.0, curb: 0.0, ramp: 0.0}
    perceived: 0.5
  branches: {every: 10, length: 2}
  label: {window: 3, beam: 2, samples: 2, lookahead_steps: 3}
fit: {hidden: [32, 32], epochs: 3, batch_size: 64, val_fraction: 0.5}
dagger: {items: 2, held_out: 1, rounds: 1, every: 10}
