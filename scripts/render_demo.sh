#!/usr/bin/env bash
# The README's demo picture: the built-in demo scan (120 frames of the handheld loop) as fused ·
# BUNDLE's raw network output (`--raw --keep all`) · what `complete` writes by default (2 cm,
# the scan where it observed, the default `--keep` rule), top-down and oblique (`sgnn-infer render`).
#
#   scripts/render_demo.sh BUNDLE OUT.png        e.g. scripts/render_demo.sh models/default docs/images/demo-completion.png
#
# Binaries: $SGNN_INFER (default: the release build in $CARGO_TARGET_DIR or target/).
set -euo pipefail
bundle=${1:?usage: render_demo.sh BUNDLE OUT.png}
png=${2:?usage: render_demo.sh BUNDLE OUT.png}
infer=${SGNN_INFER:-${CARGO_TARGET_DIR:-target}/release/sgnn-infer}
[ -x "$infer" ] || { echo "render_demo.sh: no sgnn-infer at $infer (cargo build --release -p sgnn-runtime, or set SGNN_INFER)" >&2; exit 2; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$infer" -q demo --scan-dir "$tmp/scan" --tsdf "$tmp/input.tsdf" -o "$tmp/input.glb"
# The demo world is z-up already: no up estimate.
vs=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['voxel_size_m'])" "$bundle/manifest.json")
"$infer" -q complete "$tmp/scan" -m "$bundle" --up none --raw --keep all --voxel-size "$vs" -o "$tmp/raw.glb" --save-tsdf "$tmp/raw.tsdf"
"$infer" -q complete "$tmp/scan" -m "$bundle" --up none -o "$tmp/out.glb" --save-tsdf "$tmp/out.tsdf"
"$infer" -q render "$tmp/input.tsdf" "$tmp/raw.tsdf" "$tmp/out.tsdf" -o "$png"
echo "wrote $png"
