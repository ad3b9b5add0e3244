#!/usr/bin/env bash
# End-to-end completion with the release `sgnn-infer` (what users run): scan folder → fusion at
# the model's voxel size (and at the output voxel size) → network → blend → marching cubes → GLB,
# whole scene and chunked, one process per run (so peak RSS is per run). Prints a Markdown table (scripts/bench_completion_table.py)
# of seconds per stage and peak memory, also written to scripts/bench_completion.last.md.
#
#   scripts/bench_completion.sh BUNDLE NAME=SCAN_DIR [NAME=SCAN_DIR ...]
# e.g. scripts/bench_completion.sh models/default kitchen=../shared/data/7scenes-redkitchen \
#        room=DATA/test/scene_0010/scan
# A scan folder with a gravity-direction.txt (7-Scenes) is fused with --up from it.
# Env: VOXELS="0.04 0.02" output voxel sizes (the model's own = the raw network output, a finer
#      one = the blended output; chunked runs use the first); CHUNK="128" chunk sizes to run
#      besides the whole scene; THREADS (default: all cores);
#      CARGO_TARGET_DIR; TABLE_OUT=FILE; SGNN_INFER_BIN=PATH runs that sgnn-infer instead of
#      building the release one (an A/B of two builds: one run of the script per binary).
set -euo pipefail
HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
ROOT=$(dirname "$HERE")
bundle=$(realpath "${1:?usage: bench_completion.sh BUNDLE NAME=SCAN_DIR ...}")
shift
[ $# -gt 0 ] || { echo "usage: bench_completion.sh BUNDLE NAME=SCAN_DIR ..." >&2; exit 2; }
TARGET=${CARGO_TARGET_DIR:-$ROOT/target}
OUT=$TARGET/bench_completion
TABLE_OUT=${TABLE_OUT:-$HERE/bench_completion.last.md}
CHUNK=${CHUNK:-128}
VOXELS=${VOXELS:-0.04 0.02}
mkdir -p "$OUT"
cd "$ROOT"
if [ -n "${SGNN_INFER_BIN:-}" ]; then
  bin=$(realpath "$SGNN_INFER_BIN")
else
  cargo build -q --release -p sgnn-runtime --bin sgnn-infer
  bin=$TARGET/release/sgnn-infer
fi
threads=()
[ -n "${THREADS:-}" ] && threads=(--threads "$THREADS")
summaries=()
for spec in "$@"; do
  name=${spec%%=*}
  scan=${spec#*=}
  first_voxel=${VOXELS%% *}
  runs=()
  for v in $VOXELS; do runs+=("$v:whole"); done
  for c in $CHUNK; do runs+=("$first_voxel:$c"); done
  for run in "${runs[@]}"; do
    voxel=${run%%:*}
    mode=${run#*:}
    chunk=()
    [ "$mode" != whole ] && chunk=(--chunk "$mode")
    json=$OUT/$name-$voxel-$mode.json
    echo "== $name ($voxel m, $mode)" >&2
    up=()
    [ -f "$scan/gravity-direction.txt" ] && up=(--up "$scan/gravity-direction.txt")
    "$bin" -q "${threads[@]}" complete "$scan" -m "$bundle" -o "$OUT/$name-$voxel-$mode.glb" --voxel-size "$voxel" \
      "${chunk[@]}" "${up[@]}" --summary-json "$json"
    summaries+=("$name=$mode=$json")
  done
done
{
  echo "# End-to-end completion ($(date -u +%F), $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), load average $(cut -d' ' -f1 /proc/loadavg) at the end)"
  echo
  echo "Bundle: $bundle; release sgnn-infer $(stat -c %s "$bin") bytes"
  echo
  python3 "$HERE/bench_completion_table.py" "${summaries[@]}"
} | tee "$TABLE_OUT"
