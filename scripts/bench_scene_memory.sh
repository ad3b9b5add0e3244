#!/usr/bin/env bash
# How time and peak memory of `sgnn-infer complete` grow with the size of a scene: the input
# `.tsdf` tiled 1×1, 2×1, 2×2 and 3×3 times side by side (scripts/tile_tsdf.py; copies 0.64 m
# apart, so one connected scene), each completed whole and with --chunk, one process per run
# (peak RSS is per run). Prints a Markdown table, also written to
# scripts/bench_scene_memory.last.md, with a least-squares line of peak memory against the
# predicted voxels per mode: the slope is what each voxel of scene costs, the intercept what
# the process needs whatever the scene.
#
#   scripts/bench_scene_memory.sh BUNDLE INPUT.tsdf
# e.g. scripts/bench_scene_memory.sh models/default TEST/test/scene_0010/input.tsdf
# Env: TILES="1x1 2x1 2x2 3x3"; CHUNK=128; SGNN_INFER_BIN=PATH (default: build the release one);
#      BASELINE_BIN=PATH also runs that binary on every case, alternating with the first (an
#      A/B in one sitting); CARGO_TARGET_DIR; TABLE_OUT=FILE.
set -euo pipefail
HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
ROOT=$(dirname "$HERE")
bundle=$(realpath "${1:?usage: bench_scene_memory.sh BUNDLE INPUT.tsdf}")
input=$(realpath "${2:?usage: bench_scene_memory.sh BUNDLE INPUT.tsdf}")
TARGET=${CARGO_TARGET_DIR:-$ROOT/target}
OUT=$TARGET/bench_scene_memory
TABLE_OUT=${TABLE_OUT:-$HERE/bench_scene_memory.last.md}
TILES=${TILES:-1x1 2x1 2x2 3x3}
CHUNK=${CHUNK:-128}
mkdir -p "$OUT"
cd "$ROOT"
if [ -n "${SGNN_INFER_BIN:-}" ]; then
  bin=$(realpath "$SGNN_INFER_BIN")
else
  cargo build -q --release -p sgnn-runtime --bin sgnn-infer
  bin=$TARGET/release/sgnn-infer
fi
bins=("ours=$bin")
[ -n "${BASELINE_BIN:-}" ] && bins+=("baseline=$(realpath "$BASELINE_BIN")")
rows=()
for t in $TILES; do
  nx=${t%x*}
  ny=${t#*x}
  tsdf=$OUT/tiles-$t.tsdf
  [ -f "$tsdf" ] || python3 "$HERE/tile_tsdf.py" "$input" "$tsdf" "$nx" "$ny" >&2
  for mode in whole "$CHUNK"; do
    chunk=()
    [ "$mode" != whole ] && chunk=(--chunk "$mode")
    for spec in "${bins[@]}"; do
      name=${spec%%=*}
      b=${spec#*=}
      json=$OUT/$name-$t-$mode.json
      echo "== $name, $t tiles, $mode" >&2
      rm -f "$json"
      if ! "$b" -q complete "$tsdf" -m "$bundle" -o "$OUT/$name-$t-$mode.glb" "${chunk[@]}" --summary-json "$json" 2> "$OUT/err.txt"; then
        cat "$OUT/err.txt" >&2
        json="failed: $(tail -n1 "$OUT/err.txt" | tr '|' '/')"
      fi
      rows+=("$name|$t|$mode|$json")
    done
  done
done
python3 - "$TABLE_OUT" "$input" "$bundle" "${rows[@]}" <<'EOF'
import json, os, sys
out, src, bundle, *rows = sys.argv[1:]
recs = []
for r in rows:
    name, tiles, mode, path = r.split("|", 3)
    if path.startswith("failed: "):
        recs.append(dict(name=name, tiles=tiles, mode=mode, failed=path[8:]))
        continue
    d = json.load(open(path))
    recs.append(dict(name=name, tiles=tiles, mode=mode, sites=d["input_sites"], voxels=d["predicted_voxels"],
                     net=d["seconds_network"], total=d["seconds"], rss=d["peak_rss_bytes"] / 2**20,
                     maps=d["kernel_maps"].get("peak_bytes", 0) / 2**20))
cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?")
lines = [f"# Scene size vs time and memory ({os.popen('date -u +%F').read().strip()}, {os.cpu_count()} cores, {cpu}, load average {os.getloadavg()[0]:.2f} at the end)", "",
         f"Input: `{src}` tiled side by side; model `{bundle}`; `sgnn-infer complete TILES.tsdf` (4 cm output, the default rule), one process per run.", "",
         "| binary | tiles | mode | input sites | predicted voxels | network s | total s | kernel maps held at most MiB | peak RSS MiB |",
         "|---|---|---|---:|---:|---:|---:|---:|---:|"]
for r in recs:
    if "failed" in r:
        lines.append(f"| {r['name']} | {r['tiles']} | {r['mode']} | – | – | – | – | – | failed: {r['failed']} |")
        continue
    maps = f"{r['maps']:.0f}" if r["maps"] else "–"
    lines.append(f"| {r['name']} | {r['tiles']} | {r['mode']} | {r['sites']:,} | {r['voxels']:,} | {r['net']:.2f} | {r['total']:.2f} | {maps} | {r['rss']:.0f} |")
lines += ["", "Peak RSS against predicted voxels, least squares over the tiles (MiB = intercept + slope · voxels):", "",
          "| binary | mode | intercept MiB | slope MiB per million predicted voxels |", "|---|---|---:|---:|"]
for key in sorted({(r["name"], r["mode"]) for r in recs}):
    pts = [(r["voxels"] / 1e6, r["rss"]) for r in recs if (r["name"], r["mode"]) == key and "failed" not in r]
    if len(pts) < 2:
        continue
    n = len(pts); mx = sum(p[0] for p in pts) / n; my = sum(p[1] for p in pts) / n
    sxx = sum((p[0] - mx) ** 2 for p in pts)
    slope = sum((p[0] - mx) * (p[1] - my) for p in pts) / sxx if sxx else float("nan")
    lines.append(f"| {key[0]} | {key[1]} | {my - slope * mx:.0f} | {slope:.0f} |")
text = "\n".join(lines) + "\n"
open(out, "w").write(text)
print(text)
EOF
