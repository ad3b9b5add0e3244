#!/usr/bin/env bash
# `sgnn-infer complete` of scenes through several builds, each with its own bundle (what a user
# of each release ran), alternating build by build for REPS rounds in one sitting. Prints a
# Markdown table — median total and network seconds, peak RSS, the ratio to the first build — also
# written to scripts/bench_releases.last.md.
#
#   scripts/bench_releases.sh SCAN[,SCAN...] NAME=BIN:BUNDLE [NAME=BIN:BUNDLE ...]
# (a scan folder or a .tsdf; a folder with a gravity-direction.txt is fused with --up from it)
# e.g. scripts/bench_releases.sh DATA/test/scene_0010/scan \
#        filed=/var/tmp/sgnn-infer-38c82b0:/tmp/v2/models/default now=target/release/sgnn-infer:models/default
# Env: REPS (default 3), VOXEL (default 0.04), ARGS (more `complete` options, e.g. "--chunk 128"),
#      TABLE_OUT=FILE, NOTE (a line printed under the title).
set -euo pipefail
HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
IFS=, read -r -a scans <<< "${1:?usage: bench_releases.sh SCAN[,SCAN...] NAME=BIN:BUNDLE ...}"
shift
[ $# -gt 0 ] || { echo "usage: bench_releases.sh SCAN NAME=BIN:BUNDLE ..." >&2; exit 2; }
REPS=${REPS:-3}
VOXEL=${VOXEL:-0.04}
TABLE_OUT=${TABLE_OUT:-$HERE/bench_releases.last.md}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
read -r -a extra <<< "${ARGS:-}"
for si in "${!scans[@]}"; do
  scan=$(realpath "${scans[$si]}")
  up=()
  [ -f "$scan/gravity-direction.txt" ] && up=(--up "$scan/gravity-direction.txt")
  for rep in $(seq 1 "$REPS"); do
    for spec in "$@"; do
      name=${spec%%=*}
      rest=${spec#*=}
      bin=${rest%%:*}
      bundle=${rest#*:}
      echo "== $scan, round $rep: $name" >&2
      "$bin" -q complete "$scan" -m "$bundle" -o "$out/$name.glb" --voxel-size "$VOXEL" "${up[@]}" "${extra[@]}" \
        --summary-json "$out/$si-$name-$rep.json"
    done
  done
done
names=()
for spec in "$@"; do names+=("${spec%%=*}=${spec#*=}"); done
{
  echo "# \`complete\` across builds ($(date -u '+%F %H:%M'), $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), load average $(cut -d' ' -f1 /proc/loadavg) at the end)"
  echo
  echo "${VOXEL} m, options: \`${ARGS:-none}\`; $REPS rounds per scene, the builds alternating within each round; medians."
  [ -n "${NOTE:-}" ] && { echo; echo "$NOTE"; }
  echo
  python3 - "$out" "$REPS" "${scans[*]}" "${names[@]}" <<'PY'
import json, os, statistics, sys
out, reps, scans, specs = sys.argv[1], int(sys.argv[2]), sys.argv[3].split(" "), sys.argv[4:]
print("| scene | build | binary : bundle | total s | network s | peak RSS MiB | predicted voxels | total ÷ first | every round, s |")
print("|---|---|---|---:|---:|---:|---:|---:|---|")
for si, scan in enumerate(scans):
    scene = "/".join(os.path.normpath(scan).split("/")[-2:])
    first = None
    for spec in specs:
        name, rest = spec.split("=", 1)
        runs = [json.load(open(f"{out}/{si}-{name}-{r}.json")) for r in range(1, reps + 1)]
        med = lambda key: statistics.median(r[key] for r in runs)
        total = med("seconds")
        first = first or total
        every = " · ".join(f"{r['seconds']:.2f}" for r in runs)
        print(f"| {scene} | {name} | `{rest}` | {total:.2f} | {med('seconds_network'):.2f} | {med('peak_rss_bytes') / 2**20:.0f} "
              f"| {runs[0].get('predicted_voxels', 0):,} | {total / first:.2f} | {every} |")
PY
} | tee "$TABLE_OUT"
