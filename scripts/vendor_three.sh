#!/usr/bin/env bash
# Vendors the pinned three.js files that `sgnn-infer view` embeds in its HTML pages into
# runtime/assets/three/ from the npm registry, and writes their SHA-256 sums.
#   bash scripts/vendor_three.sh           # (re)vendor THREE_VERSION
#   bash scripts/vendor_three.sh --check   # check the vendored files are npm's, byte for byte
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
ROOT="$(dirname "$HERE")"
THREE_VERSION=0.171.0
DEST="$ROOT/runtime/assets/three"
FILES=(
  LICENSE
  build/three.core.min.js
  build/three.module.min.js
  examples/jsm/loaders/GLTFLoader.js
  examples/jsm/controls/OrbitControls.js
  examples/jsm/utils/BufferGeometryUtils.js
  examples/jsm/libs/meshopt_decoder.module.js
)
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
npm install --prefix "$WORK" --no-save --no-audit --no-fund --loglevel=error "three@$THREE_VERSION" >&2
SRC="$WORK/node_modules/three"
if [ "${1:-}" = "--check" ]; then
  for f in "${FILES[@]}"; do
    cmp "$SRC/$f" "$DEST/$(basename "$f")" || { echo "runtime/assets/three/$(basename "$f") is not three@$THREE_VERSION's $f" >&2; exit 1; }
  done
  echo "runtime/assets/three: ${#FILES[@]} files identical to three@$THREE_VERSION on npm"
  exit 0
fi
mkdir -p "$DEST"
for f in "${FILES[@]}"; do
  cp "$SRC/$f" "$DEST/$(basename "$f")"
done
(cd "$DEST" && sha256sum $(for f in "${FILES[@]}"; do basename "$f"; done) > SHA256SUMS)
echo "$THREE_VERSION" > "$DEST/VERSION"
echo "vendored three@$THREE_VERSION into $DEST" >&2
