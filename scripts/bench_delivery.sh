#!/usr/bin/env bash
# Delivery sizes of one fused or completed scene, side by side with gltfpack (meshoptimizer's own
# packer, npm `gltfpack`) in one run: sgnn-infer mesh of TSDF as float GLB, --compress quantize,
# --compress meshopt, each also with --max-triangles BUDGET, and `gltfpack -cc` of the float GLB;
# sizes raw and gzip -9, triangles, and the simplification error. Writes
# scripts/bench_delivery.last.md.
#
# Usage:  scripts/bench_delivery.sh SCENE.tsdf [BUDGET]      (SGNN_INFER=binary to skip the build)
set -euo pipefail
cd "$(dirname "$0")/.."
tsdf=${1:?usage: bench_delivery.sh SCENE.tsdf [BUDGET]}
budget=${2:-100000}
GLTFPACK_VERSION=0.22.0
if [ -z "${SGNN_INFER:-}" ]; then
  cargo build -q --release -p sgnn-runtime --bin sgnn-infer
  SGNN_INFER="${CARGO_TARGET_DIR:-target}/release/sgnn-infer"
fi
if ! grep -q "\"version\": \"$GLTFPACK_VERSION\"" .tools/gltfpack/node_modules/gltfpack/package.json 2>/dev/null; then
  npm install --prefix .tools/gltfpack --no-save --no-audit --no-fund --loglevel=error "gltfpack@$GLTFPACK_VERSION"
fi
out=$(mktemp -d)
row() { # name file json
  local raw gz tri err
  raw=$(stat -c %s "$2"); gz=$(gzip -9 -c "$2" | wc -c)
  tri=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['triangles'])" "$3" 2>/dev/null || echo "–")
  err=$(python3 -c "import json,sys; d=json.load(open(sys.argv[1])); s=d.get('simplified'); v=float(sys.argv[2]); print(f\"mean {s['mean_error_m']/v:.3f}, max {s['max_error_m']/v:.2f} voxels\" if s else '–')" "$3" "$voxel" 2>/dev/null || echo "–")
  printf '| %s | %s | %.2f MB | %.2f MB | %s |\n' "$1" "$tri" "$(echo "$raw/1000000" | bc -l)" "$(echo "$gz/1000000" | bc -l)" "$err"
}
voxel=$("$SGNN_INFER" info "$tsdf" --json | python3 -c "import json,sys; d=json.load(sys.stdin); print(d['header']['voxel_size_m'])")
{
  echo "# Delivery sizes: $(basename "$tsdf")"
  echo
  echo "$(date -u +%Y-%m-%d), $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), commit $(git rev-parse --short HEAD);"
  echo "\`scripts/bench_delivery.sh $tsdf $budget\`, gltfpack $GLTFPACK_VERSION."
  echo
  echo "| output | triangles | GLB | gzip -9 | error vs the full mesh |"
  echo "|---|---:|---:|---:|---|"
  for budget_opt in "" "--max-triangles $budget"; do
    for c in none quantize meshopt; do
      name="--compress $c${budget_opt:+ $budget_opt}"
      f="$out/$c${budget_opt:+-b}.glb"
      "$SGNN_INFER" -q mesh "$tsdf" -o "$f" --compress "$c" $budget_opt --summary-json "$f.json"
      row "$name" "$f" "$f.json"
    done
    node .tools/gltfpack/node_modules/gltfpack/cli.js -i "$out/none${budget_opt:+-b}.glb" -o "$out/gp${budget_opt:+-b}.glb" -cc > /dev/null
    row "gltfpack -cc of the float GLB${budget_opt:+ ($budget_opt)}" "$out/gp${budget_opt:+-b}.glb" "$out/none${budget_opt:+-b}.glb.json"
    # gltfpack's default is 14 bits over the bounding box, coarser than our 1/64 voxel for a
    # room-sized mesh; 15 bits is finer. Ours lies between the two in precision.
    node .tools/gltfpack/node_modules/gltfpack/cli.js -i "$out/none${budget_opt:+-b}.glb" -o "$out/gp15${budget_opt:+-b}.glb" -cc -vp 15 > /dev/null
    row "gltfpack -cc -vp 15 of the float GLB${budget_opt:+ ($budget_opt)}" "$out/gp15${budget_opt:+-b}.glb" "$out/none${budget_opt:+-b}.glb.json"
  done
} > scripts/bench_delivery.last.md
rm -rf "$out"
cat scripts/bench_delivery.last.md
