#!/usr/bin/env bash
# Mutation testing (not in CI): mutmut over the modules whose rules the tests must pin down.
# Usage: scripts/mutation.sh OUT_DIR TEST_FILE...   (run from anywhere; needs mutmut in .venv:
#   .venv/bin/python -m pip install mutmut)
# Mutates a copy of the committed tree (git archive HEAD) in OUT_DIR, so neither the working tree
# nor pyproject.toml is touched; writes OUT_DIR/summary.txt (killed / survived / ... per module).
# REUSE=1 goes on in an existing OUT_DIR (same tests), keeping the verdicts it has. See docs/testing.md.
set -euo pipefail
REPO="$(cd "$(dirname "$0")/.." && pwd)"
OUT="$1"; shift
[ "$#" -gt 0 ] || { echo "mutation.sh: name the test files to run against the mutants" >&2; exit 2; }
if [ "${REUSE:-0}" = 1 ] && [ -f "$OUT/setup.cfg" ]; then
  echo "mutation.sh: going on in $OUT (results so far kept)"
else
rm -rf "$OUT" && mkdir -p "$OUT"
git -C "$REPO" archive HEAD pacerplus tests pyproject.toml  # pacerplus/ holds configs, schemas, data | tar -x -C "$OUT"
{
  echo "[mutmut]"
  echo "source_paths = pacerplus"
  echo "only_mutate ="
  for m in pacerplus/stages/evaluate/metrics.py pacerplus/stages/masks/stage.py \
           pacerplus/io/waymo/range_image.py pacerplus/stages/simulate/search.py; do echo "    $m"; done
  echo "pytest_add_cli_args_test_selection ="
  for t in "$@"; do echo "    $t"; done
  echo "pytest_add_cli_args = -p no:cacheprovider -q"
} > "$OUT/setup.cfg"
fi
PATTERNS=(
  "pacerplus.stages.evaluate.metrics.x_*"
  "pacerplus.io.waymo.range_image.x_*"
)
# masks: the rules (not the heat-map figure or the stage's file handling)
for f in hysteresis runs apply_run_lengths apply_edits compute_mask parse_edit load_edits_file; do
  PATTERNS+=("pacerplus.stages.masks.stage.x_${f}__mutmut_*")
done
# search.py: the fall rules, the stepping and the path kept (the cost terms are tuned, not specified;
# `run`, the backtracking loop, is too slow to mutate here: ~140 mutants x the simulate tests)
for f in x_fall_reason x_bilinear_height "xǁBeamSearchǁstep" "xǁBeamSearchǁis_fallen" "xǁBeamSearchǁ_backtrack"; do
  PATTERNS+=("pacerplus.stages.simulate.search.${f}__mutmut_*")
done
if [ -n "${MUTMUT_PATTERNS:-}" ]; then read -r -a PATTERNS <<< "$MUTMUT_PATTERNS"; fi  # a subset, e.g. one module
cd "$OUT"
printf '%s\n' "${PATTERNS[@]}" > patterns.txt
export MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa OMP_NUM_THREADS=1 HYPOTHESIS_PROFILE=mutation
nice -n 10 "$REPO/.venv/bin/mutmut" run --max-children "${MUTMUT_CHILDREN:-2}" "${PATTERNS[@]}" > run.log 2>&1 || true
"$REPO/.venv/bin/mutmut" results --all true > results.txt 2>&1 || true
"$REPO/.venv/bin/python" - <<'PY' > summary.txt
import collections, fnmatch, re
patterns = open("patterns.txt").read().split()
counts = collections.defaultdict(collections.Counter)
for line in open("results.txt"):
    m = re.match(r"\s*((pacerplus\.[\w.]+?)\.x\S*__mutmut_\d+): (.+)$", line.strip())
    if m and any(fnmatch.fnmatchcase(m.group(1), p) for p in patterns):
        counts[m.group(2)][m.group(3).strip()] += 1
total = collections.Counter()
for mod, c in sorted(counts.items()):
    total.update(c)
    n = sum(c.values())
    print(f"{mod}: {n} mutants, " + ", ".join(f"{k} {v}" for k, v in sorted(c.items()))
          + f"; survival {100 * c['survived'] / max(n, 1):.1f}%")
n = sum(total.values())
print(f"all: {n} mutants, " + ", ".join(f"{k} {v}" for k, v in sorted(total.items()))
      + f"; survival {100 * total['survived'] / max(n, 1):.1f}%")
PY
cat summary.txt
