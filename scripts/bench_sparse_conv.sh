#!/usr/bin/env bash
# Side-by-side CPU benchmark of the 3×3×3 submanifold sparse convolution, on ONE voxel set:
#   ours    runtime/benches/sparse_conv.rs (criterion): kernel-map build, forward and
#           forward+backward at 1 and 2 threads for C = 16, 32, 48, 64, and this machine's sgemm
#           rate (matrixmultiply); it writes the voxel set to $RESULTS/coords.npy
#   peers   scripts/bench_sparse_conv_peers.py on that file: PyTorch gather→mm→index_add_,
#           spconv 2.3.8 SubMConv3d (wrong output at 2 threads; the JSON records its error) and
#           dense Conv3d on the bounding-box grid (C ≤ 32, if it fits ~8 GB), 1 and 2 threads
# then prints one Markdown table (scripts/bench_sparse_conv_table.py) with effective GFLOP/s,
# sgemm rates, ours/spconv ratios and machine facts, also written to
# scripts/bench_sparse_conv.last.md.
#
# Usage:  scripts/bench_sparse_conv.sh [--only-ours | --only-peers]
#   --only-ours    run the criterion bench only (the table keeps the last peers.json, if any)
#   --only-peers   run the peers only, on the coords.npy of an earlier run of ours
# Env:    REPS=3                       peers: timed calls after one warm-up (medians reported)
#         CHANNELS="16 32 48 64"       peers: channel counts
#         MATMUL_NUM_THREADS=1         ours: matrixmultiply's own thread pool (its default is every
#                                      physical core for large products, which would put the
#                                      one-call sgemm rows, and any large GEMM of a t1 kernel, on
#                                      2 cores); 1 keeps "1 thread" true and sgemm per core
#         CARGO_TARGET_DIR             criterion output lives in $CARGO_TARGET_DIR/criterion
#                                      (default target/)
#         RESULTS=DIR                  coords.npy, peers.json and logs
#                                      (default $CARGO_TARGET_DIR/bench_sparse_conv)
#         TABLE_OUT=FILE               where the table goes (default scripts/bench_sparse_conv.last.md)
#         BENCH_CPUS=LIST / BENCH_NICE=N  run everything under taskset -c LIST / nice -n N
#                                      (functional tests on a busy machine only)
# First run creates the ignored venv .venv-peers at the repository root (python3 -m venv; pip,
# PyPI only: numpy torch==2.15.0 spconv==2.3.8, about 5 GB with torch's CUDA wheels).
# Numbers taken with a load average above ~1.5 on this 2-core machine are pessimistic.
set -euo pipefail

HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
ROOT=$(dirname "$HERE")
TARGET=${CARGO_TARGET_DIR:-$ROOT/target}
CRIT=$TARGET/criterion
RESULTS=${RESULTS:-$TARGET/bench_sparse_conv}
REPS=${REPS:-3}
CHANNELS=${CHANNELS:-16 32 48 64}
export MATMUL_NUM_THREADS=${MATMUL_NUM_THREADS-1}
VENV=$ROOT/.venv-peers
TABLE_OUT=${TABLE_OUT:-$HERE/bench_sparse_conv.last.md}
RUN_OURS=1 RUN_PEERS=1

while [[ $# -gt 0 ]]; do
  case $1 in
    --only-ours) RUN_PEERS=0 ;;
    --only-peers) RUN_OURS=0 ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d'; exit 0 ;;
    *) echo "unknown argument: $1 (try --help)" >&2; exit 2 ;;
  esac
  shift
done
[[ $RUN_OURS == 1 || $RUN_PEERS == 1 ]] || { echo "--only-ours and --only-peers exclude each other" >&2; exit 2; }

log() { echo "[bench_sparse_conv] $*" >&2; }
loadavg() { cut -d' ' -f1-3 /proc/loadavg; }

PIN=()
[[ -n ${BENCH_CPUS:-} ]] && PIN+=(taskset -c "$BENCH_CPUS")
[[ -n ${BENCH_NICE:-} ]] && PIN+=(nice -n "$BENCH_NICE")

mkdir -p "$RESULTS"
COORDS=$RESULTS/coords.npy

# ---------------------------------------------------------------- environment (idempotent)
has_torch() {
  [[ -x $VENV/bin/python ]] &&
    "$VENV/bin/python" -c "import sys, numpy, torch; sys.exit(not torch.__version__.startswith('2.15.0'))" >/dev/null 2>&1
}
has_spconv() {
  "$VENV/bin/python" -c "import sys, torch, spconv; sys.exit(spconv.__version__ != '2.3.8')" >/dev/null 2>&1
}

ensure_venv() {
  if ! has_torch; then
    log "setting up $VENV (PyPI: numpy torch==2.15.0 spconv==2.3.8; several GB)"
    [[ -x $VENV/bin/python ]] || python3 -m venv "$VENV"
    "$VENV/bin/pip" install -q numpy torch==2.15.0
    has_torch || { log "torch 2.15.0 does not import from $VENV"; exit 1; }
  fi
  # spconv is optional: the peers script records it as skipped if it does not import
  has_spconv || "$VENV/bin/pip" install -q spconv==2.3.8 || log "spconv==2.3.8 did not install; it will be skipped"
}

[[ $RUN_PEERS == 1 ]] && ensure_venv

# ---------------------------------------------------------------- measure
LOAD_START=$(loadavg)
DATE=$(date -u '+%Y-%m-%d %H:%M UTC')
log "start: load $LOAD_START, $(nproc) cores, results in $RESULTS"

if [[ $RUN_OURS == 1 ]]; then
  log "ours: cargo bench -p sgnn-runtime --bench sparse_conv (criterion output in $CRIT, MATMUL_NUM_THREADS=${MATMUL_NUM_THREADS:-unset})"
  (cd "$ROOT" && SGNN_BENCH_COORDS=$COORDS "${PIN[@]}" cargo bench -p sgnn-runtime --bench sparse_conv) \
    2>&1 | tee "$RESULTS/ours.log" >&2
  [[ -f $COORDS ]] || { log "the bench did not write $COORDS"; exit 1; }
fi

if [[ $RUN_PEERS == 1 ]]; then
  [[ -f $COORDS ]] || { log "no $COORDS: run without --only-peers first (ours writes the voxel set)"; exit 1; }
  # shellcheck disable=SC2086  # CHANNELS is a list
  "${PIN[@]}" "$VENV/bin/python" "$HERE/bench_sparse_conv_peers.py" --coords "$COORDS" \
    --out "$RESULTS/peers.json" --reps "$REPS" --channels $CHANNELS 2> >(tee "$RESULTS/peers.log" >&2)
fi
LOAD_END=$(loadavg)

# ---------------------------------------------------------------- report
CPU=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//' || true)
REV=$(git -C "$ROOT" rev-parse --short HEAD 2>/dev/null || echo "unknown")
git -C "$ROOT" diff --quiet HEAD 2>/dev/null || REV+=" (+ uncommitted changes)"
RAN="ours $([[ $RUN_OURS == 1 ]] && echo yes || echo no), peers $([[ $RUN_PEERS == 1 ]] && echo yes || echo no)"
[[ ${#PIN[@]} -gt 0 ]] && RAN+=", under ${PIN[*]}"
python3 "$HERE/bench_sparse_conv_table.py" "$RESULTS" --criterion "$CRIT" --out "$TABLE_OUT" \
  --fact "date=$DATE" --fact "nproc=$(nproc)" --fact "cpu=${CPU:-unknown}" \
  --fact "load_start=$LOAD_START" --fact "load_end=$LOAD_END" \
  --fact "measured this run=$RAN" --fact "repo=$REV" --fact "MATMUL_NUM_THREADS=${MATMUL_NUM_THREADS:-unset}"
log "table written to $TABLE_OUT"
