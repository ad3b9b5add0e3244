#!/usr/bin/env bash
# Which layers make tract's dense stage slow at large grids: each layer of models/default's dense
# stage as a single-layer ONNX model at the shapes of a 32×32×64 coarse grid, timed in tract (the
# runtime's DenseStage, runtime/benches/dense_stage.rs, one thread) and onnxruntime (one thread)
# in one run. A minimal reproduction to report upstream. Writes scripts/tract_layer_repro.last.md.
#
#   scripts/tract_layer_repro.sh
# Uses .venv-onnx (onnxruntime 1.31.1, made by scripts/test.sh).
set -euo pipefail
HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
ROOT=$(dirname "$HERE")
cd "$ROOT"
OUT=${CARGO_TARGET_DIR:-$ROOT/target}/tract_layer_repro
mkdir -p "$OUT"
"$ROOT/.venv-onnx/bin/python" "$HERE/tract_layer_repro.py" "$OUT" > "$OUT/ort.txt"
{
  echo "# tract vs onnxruntime per layer ($(date -u +%F), $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), load average $(cut -d' ' -f1 /proc/loadavg))"
  echo
  echo "tract $(grep -m1 -A1 'name = "tract-onnx"' Cargo.lock | grep version | cut -d'"' -f2), onnxruntime 1.31.1; one thread each, medians of 7 runs after a warm-up."
  echo
  echo "| layer | input grid | GFLOP | tract ms | onnxruntime ms | tract ÷ ort | tract GFLOP/s | ort GFLOP/s |"
  echo "|---|---|---:|---:|---:|---:|---:|---:|"
  while read -r name cin grid ort_ms gflop; do
    line=$(cargo bench -q -p sgnn-runtime --bench dense_stage -- "$OUT/$name.onnx" "$cin" "$grid" 2>/dev/null | tail -1)
    tract_ms=$(python3 -c "import json,sys; print(json.loads(sys.argv[1])['median_ms'])" "$line")
    python3 -c "
t, o, g = $tract_ms, $ort_ms, $gflop
print(f'| $name | $grid | {g:.2f} | {t:.1f} | {o:.1f} | {t / o:.2f} | {g / t * 1e3:.1f} | {g / o * 1e3:.1f} |')"
  done < "$OUT/ort.txt"
} | tee "$HERE/tract_layer_repro.last.md"
