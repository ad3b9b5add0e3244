#!/usr/bin/env bash
# Regenerates runtime/tests/golden/tiny/: a tiny trained bundle, an input TSDF and the outputs
# burn (the reference implementation) computes for it. The runtime's golden test must reproduce
# expected.json on every run (sites identical, values within 1e-5).
#
#   scripts/gen_golden_bundle.sh
#
# Steps: render the built-in demo room (24 frames) → a self-supervised pair at 10 cm → train the
# tiny configuration below for 150 iterations → export → predict the full input with burn.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-/var/tmp/sgnn-target}"
cargo build -q --workspace --bins
bin="$CARGO_TARGET_DIR/debug"
out=runtime/tests/golden/tiny
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$bin/sgnn-infer" --quiet demo --frames 24 --scan-dir "$work/scan" -o "$work/demo.glb" --voxel-size 0.1
"$bin/sgnn" data real "$work/scan" -o "$work/pair" --voxel-size 0.1 --input-frames every:2 > /dev/null
cat > "$work/tiny.json" <<'JSON'
{
  "seed": 5,
  "voxel_size": 0.1,
  "model": { "levels": 3, "encoder_dim": 4, "dense": { "enc": [6, 8], "dec": [8, 6], "c_out": 6 }, "refine_dim": 4, "fcn_scales": 2 },
  "crop": { "dims": [16, 16, 32], "levels": 3, "min_input_voxels": 20 },
  "schedule": { "level_iterations": 20, "fade": 0 },
  "batch_size": 2,
  "iterations": 150,
  "checkpoint_every": 150,
  "validate_every": 0
}
JSON
"$bin/sgnn" train --config "$work/tiny.json" --data "$work/pair" -o "$work/run" > /dev/null
rm -rf "$out"
mkdir -p "$out"
"$bin/sgnn" export "$work/run" -o "$out/bundle"
cp "$work/pair/input.tsdf" "$out/input.tsdf"
"$bin/sgnn" predict "$work/run" "$out/input.tsdf" --golden "$out/expected.json"
du -sh "$out"
