#!/usr/bin/env bash
# Side-by-side TSDF fusion + meshing benchmark: sgnn-infer vs Open3D, in one run.
#
# Measures, on the real 7-Scenes kitchen (500 frames 640x480; voxel 2 cm, truncation 3 voxels =
# 6 cm, depth 0.4-4.0 m, no gravity rotation):
#   ours                        sgnn-infer fuse + sgnn-infer mesh (numbers from --summary-json)
#   Open3D 0.20.0 VoxelBlockGrid       (the anchor: 288 frames/s on synthetic frames, 2 cores)
#   Open3D 0.19.0 VoxelBlockGrid
#   Open3D 0.19.0 ScalableTSDFVolume   (legacy; 0.20.0's integrates nothing)
# and prints one Markdown table (frames/s of integration, fuse wall, mesh seconds, triangles,
# peak RSS, ours/peer ratios) with the machine facts; the table is also written to
# scripts/bench_fusion.last.md. Open3D side: scripts/bench_fusion_open3d.py; table:
# scripts/bench_fusion_table.py.
#
# Usage:  scripts/bench_fusion.sh [--only-open3d] [--only-ours] [--reps N]
# Env:    KITCHEN=/path/to/scan       (default /work/shared/data/7scenes-redkitchen)
#         SGNN_INFER=/path/to/binary  (skip the cargo build and use this binary)
#         SKIP_OURS=1 / SKIP_OPEN3D=1 (same as --only-open3d / --only-ours)
#         REPS=3                      (passes per system; medians are reported)
#         THREADS=1                   (ours: RAYON_NUM_THREADS=1; Open3D: OMP_NUM_THREADS=1 +
#                                      taskset -c 0; THREADS=N generalises to cores 0..N-1).
#                                      Unset = all cores for both.
#         BENCH_CPUS=LIST / BENCH_NICE=N  run everything under taskset -c LIST / nice -n N
#                                      (for functional tests on a busy machine only)
#         KEEP_TMP=1                  keep the results folder (TSDF, meshes, JSON)
# First run creates the ignored venvs .venv-o3d020 and .venv-o3d019 (pip, PyPI only).
set -euo pipefail

HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
ROOT=$(dirname "$HERE")
KITCHEN=${KITCHEN:-/work/shared/data/7scenes-redkitchen}
REPS=${REPS:-3}
SKIP_OURS=${SKIP_OURS:-0}
SKIP_OPEN3D=${SKIP_OPEN3D:-0}
THREADS=${THREADS:-}
VOXEL=0.02 TRUNC_VOX=3 DEPTH_MIN=0.4 DEPTH_MAX=4.0
VENV020=$ROOT/.venv-o3d020
VENV019=$ROOT/.venv-o3d019

while [[ $# -gt 0 ]]; do
  case $1 in
    --only-open3d) SKIP_OURS=1 ;;
    --only-ours) SKIP_OPEN3D=1 ;;
    --reps) REPS=$2; shift ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d'; exit 0 ;;
    *) echo "unknown argument: $1 (try --help)" >&2; exit 2 ;;
  esac
  shift
done

log() { echo "[bench_fusion] $*" >&2; }
is_root() { [[ $(id -u) == 0 ]]; }
loadavg() { cut -d' ' -f1-3 /proc/loadavg; }

[[ -f $KITCHEN/intrinsics.txt && -d $KITCHEN/depth && -d $KITCHEN/pose ]] ||
  { log "no scan at $KITCHEN (need intrinsics.txt, depth/, pose/)"; exit 1; }

# ---------------------------------------------------------------- environment (idempotent)
ensure_syslibs() {  # open3d's pybind module links libusb-1.0 and libgomp
  local need=()
  ldconfig -p | grep -q 'libusb-1.0.so.0' || need+=(libusb-1.0-0)
  ldconfig -p | grep -q 'libgomp.so.1' || need+=(libgomp1)
  if [[ ${#need[@]} -gt 0 ]]; then
    if is_root; then
      log "apt-get install ${need[*]}"
      apt-get update -qq && apt-get install -y -qq "${need[@]}" >/dev/null
    else
      log "missing ${need[*]} (not root: install them, or open3d may fail to import)"
    fi
  fi
}

has_open3d() {  # venv_dir version
  [[ -x $1/bin/python ]] &&
    "$1/bin/python" -c "import sys, open3d; sys.exit(open3d.__version__ != '$2')" >/dev/null 2>&1
}

ensure_venv() {  # venv_dir version
  has_open3d "$1" "$2" && return 0
  log "setting up $1 with open3d==$2 (PyPI)"
  [[ -x $1/bin/python ]] || python3 -m venv "$1"
  "$1/bin/pip" install -q --upgrade pip
  "$1/bin/pip" install -q "open3d==$2"
  # Open3D's wheel links libusb-1.0, which a minimal Debian lacks.
  if ! has_open3d "$1" "$2" && ! ldconfig -p | grep -q libusb-1.0 && is_root && command -v apt-get >/dev/null; then
    log "installing libusb-1.0-0 (Debian apt) for Open3D"
    apt-get install -y -q libusb-1.0-0 >/dev/null
  fi
  has_open3d "$1" "$2" || { log "open3d $2 does not import from $1"; "$1/bin/python" -c "import open3d"; exit 1; }
}

TIME_BIN=
if [[ -x /usr/bin/time ]] && /usr/bin/time -v true >/dev/null 2>&1; then
  TIME_BIN=/usr/bin/time
elif is_root && command -v apt-get >/dev/null; then
  log "installing GNU time for max-RSS reports"
  if (apt-get update -qq && apt-get install -y -qq time >/dev/null) && [[ -x /usr/bin/time ]]; then
    TIME_BIN=/usr/bin/time
  fi
fi
[[ -n $TIME_BIN ]] || log "/usr/bin/time -v unavailable: max-RSS column comes from the programs only"

timed() {  # report_file cmd...   (runs cmd under /usr/bin/time -v when available)
  local rep=$1; shift
  if [[ -n $TIME_BIN ]]; then "$TIME_BIN" -v -o "$rep" "$@"; else "$@"; fi
}

# ---------------------------------------------------------------- thread / CPU placement
OURS_ENV=() PEER_ENV=() PEER_PIN=() ALL_PIN=()
if [[ -n $THREADS ]]; then
  OURS_ENV=(RAYON_NUM_THREADS="$THREADS")
  PEER_ENV=(OMP_NUM_THREADS="$THREADS")
  # Open3D 0.20.0 uses TBB, which ignores OMP_NUM_THREADS but honours the affinity mask.
  PEER_PIN=(taskset -c "0-$((THREADS - 1))")
fi
[[ -n ${BENCH_CPUS:-} ]] && { ALL_PIN=(taskset -c "$BENCH_CPUS"); PEER_PIN=(); }
[[ -n ${BENCH_NICE:-} ]] && ALL_PIN+=(nice -n "$BENCH_NICE")

OUT=$(mktemp -d "${TMPDIR:-/tmp}/bench_fusion.XXXXXX")
mkdir -p "$OUT/ours" "$OUT/ours_same" "$OUT/peers"
if [[ ${KEEP_TMP:-0} == 1 ]]; then log "results kept in $OUT"; else trap 'rm -rf "$OUT"' EXIT; fi

# ---------------------------------------------------------------- setup + build
if [[ $SKIP_OPEN3D != 1 ]]; then
  ensure_syslibs
  ensure_venv "$VENV020" 0.20.0
  ensure_venv "$VENV019" 0.19.0
fi
if [[ $SKIP_OURS != 1 ]]; then
  if [[ -n ${SGNN_INFER:-} ]]; then
    BIN=$SGNN_INFER
  else
    log "cargo build --release -p sgnn-runtime --bin sgnn-infer"
    (cd "$ROOT" && cargo build --release -p sgnn-runtime --bin sgnn-infer)
    BIN=${CARGO_TARGET_DIR:-$ROOT/target}/release/sgnn-infer
  fi
  [[ -x $BIN ]] || { log "no executable at $BIN"; exit 1; }
fi

# ---------------------------------------------------------------- measure
LOAD_START=$(loadavg)
DATE=$(date -u '+%Y-%m-%d %H:%M UTC')
log "start: load $LOAD_START, $(nproc) cores, reps $REPS, threads ${THREADS:-all}"

if [[ $SKIP_OURS != 1 ]]; then
  for r in $(seq 1 "$REPS"); do
    log "ours: fuse (pass $r/$REPS)"
    rm -f "$OUT/kitchen.tsdf"
    timed "$OUT/ours/time_fuse.$r.txt" env "${OURS_ENV[@]}" "${ALL_PIN[@]}" \
      "$BIN" fuse "$KITCHEN" -o "$OUT/kitchen.tsdf" --voxel-size "$VOXEL" --trunc "$TRUNC_VOX" \
      --summary-json "$OUT/ours/fuse.$r.json"
    log "ours: mesh (pass $r/$REPS)"
    timed "$OUT/ours/time_mesh.$r.txt" env "${OURS_ENV[@]}" "${ALL_PIN[@]}" \
      "$BIN" mesh "$OUT/kitchen.tsdf" -o "$OUT/kitchen.ply" --summary-json "$OUT/ours/mesh.$r.json"
  done
  # The same work as Open3D does: projective distances, no free-space carving (no known state).
  for r in $(seq 1 "$REPS"); do
    log "ours (--projective --no-carve): fuse + mesh (pass $r/$REPS)"
    rm -f "$OUT/kitchen.tsdf"
    timed "$OUT/ours_same/time_fuse.$r.txt" env "${OURS_ENV[@]}" "${ALL_PIN[@]}" \
      "$BIN" fuse "$KITCHEN" -o "$OUT/kitchen.tsdf" --voxel-size "$VOXEL" --trunc "$TRUNC_VOX" \
      --projective --no-carve --summary-json "$OUT/ours_same/fuse.$r.json"
    timed "$OUT/ours_same/time_mesh.$r.txt" env "${OURS_ENV[@]}" "${ALL_PIN[@]}" \
      "$BIN" mesh "$OUT/kitchen.tsdf" -o "$OUT/kitchen.ply" --summary-json "$OUT/ours_same/mesh.$r.json"
  done
fi

if [[ $SKIP_OPEN3D != 1 ]]; then
  for spec in "o3d020-vbg $VENV020 vbg" "o3d019-vbg $VENV019 vbg" "o3d019-scalable $VENV019 scalable"; do
    read -r key venv method <<<"$spec"
    log "Open3D: $key ($REPS passes)"
    timed "$OUT/peers/$key.time.txt" env "${PEER_ENV[@]}" "${PEER_PIN[@]}" "${ALL_PIN[@]}" \
      "$venv/bin/python" "$HERE/bench_fusion_open3d.py" --data "$KITCHEN" --method "$method" \
      --voxel "$VOXEL" --trunc-voxels "$TRUNC_VOX" --depth-min "$DEPTH_MIN" --depth-max "$DEPTH_MAX" \
      --reps "$REPS" --label "$key" --json "$OUT/peers/$key.json" >/dev/null
  done
fi
LOAD_END=$(loadavg)

# ---------------------------------------------------------------- report
CPU=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//' || true)
REV=$(git -C "$ROOT" rev-parse --short HEAD 2>/dev/null || echo "uncommitted")
PLACE="threads ${THREADS:-all cores}"
[[ -n ${BENCH_CPUS:-} ]] && PLACE+=", taskset -c $BENCH_CPUS"
[[ -n ${BENCH_NICE:-} ]] && PLACE+=", nice $BENCH_NICE"
{
  echo "### TSDF fusion + meshing, 7-Scenes redkitchen ($(ls "$KITCHEN/depth" | wc -l) frames 640×480)"
  echo
  python3 "$HERE/bench_fusion_table.py" "$OUT" \
    --fact "date=$DATE" --fact "nproc=$(nproc)" --fact "cpu=${CPU:-unknown}" \
    --fact "load_start=$LOAD_START" --fact "load_end=$LOAD_END" \
    --fact "placement=$PLACE" --fact "repo=$REV"
} | tee "$HERE/bench_fusion.last.md"
log "table written to scripts/bench_fusion.last.md"
