#!/usr/bin/env bash
# Ships a trained run as models/NAME: exports the bundle (manifest + layer plan, dense.onnx,
# sparse.safetensors, and the run's training/config.json, metrics.jsonl, curves.png), then
# completes one held-out scene with the portable runtime and renders input | prediction | target
# | ground truth into models/NAME/preview.png. The model card is models/README.md.
#
#   scripts/ship_model.sh RUN NAME SCENE_DIR      (RUN: a run folder — its newest checkpoint — or one
#                                                  of its steps, RUN/validated/step-N or
#                                                  RUN/checkpoints/step-N; SCENE_DIR: a generated scene
#                                                  with input.tsdf, target.tsdf and gt.tsdf, e.g.
#                                                  DATA/val/scene_0100)
set -euo pipefail
cd "$(dirname "$0")/.."
run=${1:?usage: ship_model.sh RUN NAME SCENE_DIR}
name=${2:?usage: ship_model.sh RUN NAME SCENE_DIR}
scene=${3:?usage: ship_model.sh RUN NAME SCENE_DIR}
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-/var/tmp/sgnn-target}"
# $SGNN and $SGNN_INFER name prebuilt binaries (e.g. release builds); otherwise the debug build.
if [ -z "${SGNN:-}" ] || [ -z "${SGNN_INFER:-}" ]; then
  cargo build -q --workspace --bins
fi
sgnn=${SGNN:-$CARGO_TARGET_DIR/debug/sgnn}
infer=${SGNN_INFER:-$CARGO_TARGET_DIR/debug/sgnn-infer}
# The curves are the run's (a step folder's run is two levels up).
root=$run
[ -f "$run/state.json" ] && root=$(dirname "$(dirname "$run")")
"$sgnn" curves "$root"
"$sgnn" export "$run" -o "models/$name"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$infer" -q complete "$scene/input.tsdf" -m "models/$name" -o "$tmp/pred.glb" --save-tsdf "$tmp/pred.tsdf"
"$infer" -q render "$scene/input.tsdf" "$tmp/pred.tsdf" "$scene/target.tsdf" "$scene/gt.tsdf" -o "models/$name/preview.png"
"$infer" info "models/$name"
du -sh "models/$name"
