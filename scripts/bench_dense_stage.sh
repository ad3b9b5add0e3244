#!/usr/bin/env bash
# The dense coarse stage of a bundle in tract (ours, runtime/benches/dense_stage.rs) vs
# onnxruntime (scripts/bench_dense_stage.py), on the same ONNX file and the same inputs, in one
# run; the table (with the outputs' max |Δ|) goes to standard output and
# scripts/bench_dense_stage.last.md.
#
#   scripts/bench_dense_stage.sh BUNDLE [X,Y,Z ...]      (coarse grids; default 8,8,16 28,12,8 32,32,64)
# Env: REPS=10 timed runs per grid; CARGO_TARGET_DIR; TABLE_OUT=FILE.
# Uses .venv-onnx (onnxruntime 1.31.1, made by scripts/test.sh; created here if missing).
set -euo pipefail
HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
ROOT=$(dirname "$HERE")
bundle=$(realpath "${1:?usage: bench_dense_stage.sh BUNDLE [X,Y,Z ...]}")
shift
TARGET=${CARGO_TARGET_DIR:-$ROOT/target}
OUT=$TARGET/bench_dense_stage
TABLE_OUT=${TABLE_OUT:-$HERE/bench_dense_stage.last.md}
mkdir -p "$OUT"
VENV=$ROOT/.venv-onnx
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q onnxruntime==1.31.1 onnx numpy
fi
cd "$ROOT"
cargo bench -q -p sgnn-runtime --bench dense_stage -- "$bundle" "$OUT" "$@" | tee "$OUT/tract.jsonl"
{
  echo "# Dense stage: tract vs onnxruntime ($(date -u +%F), $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs))"
  echo
  echo "Bundle: $bundle"
  echo
  "$VENV/bin/python" "$HERE/bench_dense_stage.py" "$bundle" "$OUT" "$OUT/tract.jsonl"
} | tee "$TABLE_OUT"
