#!/usr/bin/env bash
# Trains the default model, every ablation and the soft-mask variant at one short, equal cost
# (configs/short.json merged into each), then evaluates each on the test split of TEST_DATA
# (default DATA) and on the kitchen pair if given, and writes RUNS/summary.md with one row per run.
# Resumable: rerun to continue an interrupted run (finished runs and evaluations are skipped).
#
#   scripts/run_ablations.sh DATA RUNS [KITCHEN_PAIR [TEST_DATA]]
#
# NAMES="default ablation-levels3" runs only those, in that order; SGNN_BIN=PATH uses that binary
# instead of building one (so that rebuilding the tree cannot change a comparison half-way).
# Two invocations side by side (disjoint NAMES, RAYON_NUM_THREADS=1 each) gain nothing on 2 cores:
# measured 4.5-5 s/it each with every level, against 2.2-2.5 s/it for one run alone on 2 threads.
set -euo pipefail
cd "$(dirname "$0")/.."
data=${1:?usage: run_ablations.sh DATA RUNS [KITCHEN_PAIR]}
runs=${2:?usage: run_ablations.sh DATA RUNS [KITCHEN_PAIR]}
kitchen=${3:-}
test_data=${4:-$data}
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-/var/tmp/sgnn-target}"
if [ -n "${SGNN_BIN:-}" ]; then
  sgnn=$SGNN_BIN
else
  cargo build -q --bin sgnn
  sgnn="$CARGO_TARGET_DIR/debug/sgnn"
fi
mkdir -p "$runs"
# The paper's ablations, then our soft-mask variants (configs/README.md).
all="default ablation-no-masking ablation-crop-holes ablation-levels3 ablation-ground-truth ablation-original-weight soft-mask soft-mask-weak"
names=${NAMES:-$all}
for name in $names; do
  case " $all " in *" $name "*) ;; *) echo "run_ablations.sh: unknown run $name (one of: $all)" >&2; exit 2 ;; esac
  cfg="$runs/$name.json"
  if [ "$name" = default ]; then
    cp configs/short.json "$cfg"
  else
    python3 - "$cfg" configs/short.json "configs/$name.json" <<'PY'
import json, sys
def merge(a, b):
    for k, v in b.items():
        a[k] = merge(a.get(k, {}), v) if isinstance(v, dict) and isinstance(a.get(k), dict) else v
    return a
out, *parts = sys.argv[1:]
cfg = {}
for p in parts:
    cfg = merge(cfg, json.load(open(p)))
json.dump(cfg, open(out, "w"), indent=2)
PY
  fi
  if [ ! -f "$runs/$name/eval/summary.json" ]; then
    resume=()
    [ -f "$runs/$name/latest.json" ] && resume=(--resume)
    "$sgnn" train --config "$cfg" --data "$data" -o "$runs/$name" "${resume[@]}"
    "$sgnn" export "$runs/$name" -o "$runs/$name/bundle"
    real=()
    [ -n "$kitchen" ] && real=(--real "$kitchen")
    rm -rf "$runs/$name/eval.tmp"
    "$sgnn" eval -m "$runs/$name/bundle" --data "$test_data" "${real[@]}" -o "$runs/$name/eval.tmp" > /dev/null
    rm -rf "$runs/$name/eval" && mv "$runs/$name/eval.tmp" "$runs/$name/eval"
  fi
  echo "== $name: $runs/$name/eval/summary.md"
done
rows=()
for name in $all; do
  [ -f "$runs/$name/eval/summary.json" ] && rows+=("$name=$runs/$name/eval")
done
python3 scripts/ablation_table.py "${rows[@]}" > "$runs/summary.md.$$.tmp"
mv "$runs/summary.md.$$.tmp" "$runs/summary.md"
echo "wrote $runs/summary.md"
