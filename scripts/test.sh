#!/usr/bin/env bash
# Runs every test of the workspace — the README's test command, and what CI (.ci/run) calls.
#
# Installs what the tests need into ignored folders of the project (.tools/: the Khronos glTF
# validator from npm; .venv-onnx/: onnxruntime and onnx from PyPI, for the ONNX cross-checks) and
# Debian's chromium (apt, for the viewer page), checks the vendored three.js is npm's, then checks that sgnn-runtime does not depend on burn, formatting, lints,
# docs, and runs the test suite. Set CARGO_TARGET_DIR to reuse a build directory.
set -euo pipefail
cd "$(dirname "$0")/.."

GLTF_VALIDATOR_VERSION=2.0.0-dev.3.10
step() { printf '\n== %s\n' "$*"; }

step "tools: gltf-validator $GLTF_VALIDATOR_VERSION (npm, into .tools/)"
if ! grep -q "\"version\": \"$GLTF_VALIDATOR_VERSION\"" .tools/node_modules/gltf-validator/package.json 2>/dev/null; then
  mkdir -p .tools
  npm install --prefix .tools --no-save --no-audit --no-fund --loglevel=error "gltf-validator@$GLTF_VALIDATOR_VERSION"
fi
GLTF_TRANSFORM_VERSION=4.5.1
MESHOPTIMIZER_VERSION=0.22.0
step "tools: glTF-Transform $GLTF_TRANSFORM_VERSION + meshoptimizer $MESHOPTIMIZER_VERSION (npm, into .tools/; the independent GLB decoder)"
if ! grep -q "\"version\": \"$GLTF_TRANSFORM_VERSION\"" .tools/node_modules/@gltf-transform/extensions/package.json 2>/dev/null \
  || ! grep -q "\"version\": \"$MESHOPTIMIZER_VERSION\"" .tools/node_modules/meshoptimizer/package.json 2>/dev/null; then
  npm install --prefix .tools --no-save --no-audit --no-fund --loglevel=error "gltf-validator@$GLTF_VALIDATOR_VERSION" \
    "@gltf-transform/core@$GLTF_TRANSFORM_VERSION" "@gltf-transform/extensions@$GLTF_TRANSFORM_VERSION" "meshoptimizer@$MESHOPTIMIZER_VERSION"
fi
export SGNN_REQUIRE_VALIDATOR=1

step "tools: Chromium (Debian's chromium, for the viewer page test) and the vendored three.js against npm"
if ! [ -x /usr/bin/chromium ]; then
  SUDO=""
  [ "$(id -u)" = 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends chromium > /dev/null
fi
export SGNN_REQUIRE_BROWSER=1
bash scripts/vendor_three.sh --check

ONNXRUNTIME_VERSION=1.31.1
step "tools: onnxruntime $ONNXRUNTIME_VERSION + onnx (PyPI, into .venv-onnx/)"
if ! .venv-onnx/bin/python -c "import onnxruntime, onnx, sys; sys.exit(onnxruntime.__version__ != '$ONNXRUNTIME_VERSION')" 2>/dev/null; then
  python3 -m venv .venv-onnx
  .venv-onnx/bin/pip install -q --disable-pip-version-check "onnxruntime==$ONNXRUNTIME_VERSION" onnx
fi
ORT_DYLIB_PATH="$(.venv-onnx/bin/python -c 'import onnxruntime, glob, os; print(glob.glob(os.path.join(os.path.dirname(onnxruntime.__file__), "capi", "libonnxruntime.so.*"))[0])')"
export ORT_DYLIB_PATH SGNN_ONNX_PYTHON="$PWD/.venv-onnx/bin/python" SGNN_REQUIRE_ONNX=1

step "sgnn-runtime must not depend on burn"
if cargo tree -p sgnn-runtime --edges normal,build --prefix none | grep -i burn; then
  echo "error: sgnn-runtime depends on burn (cargo tree -p sgnn-runtime)" >&2
  exit 1
fi

step "cargo fmt --check"
cargo fmt --all --check

step "cargo clippy -D warnings"
cargo clippy --workspace --all-targets --quiet -- -D warnings

step "cargo doc (warnings are errors)"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --quiet

step "cargo test"
cargo test --workspace -- "$@"
