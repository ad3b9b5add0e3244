#!/usr/bin/env bash
# The training data of the shipped model (configs/default-v2.json): generator-v2 rooms at 4 cm in
# four sets, mixed with repeated --data: handheld walks with a random half of the frames as input
# (the ablation series' set), tripod panoramas with denser furniture, handheld walks with one
# contiguous half as input, and noise-free depth with a random 30 % as input. Each set is split
# 80/10/10 train/val/test by scene. Writes OUT/{synth4,pano,block,ideal}; about 25 min on the
# 2-core dev machine, 6 GB on disk (scans deleted after fusion except in the first set).
#
# Usage:  scripts/make_training_data.sh OUT [SGNN_BINARY]
set -euo pipefail
out=${1:?usage: make_training_data.sh OUT [SGNN_BINARY]}
sgnn=${2:-sgnn}
mkdir -p "$out"
"$sgnn" data generate --scenes 120 --seed 1 --voxel-size 0.04 -o "$out/synth4"
"$sgnn" data generate --scenes 120 --seed 3 --voxel-size 0.04 --trajectory panoramas --density 1.5 --no-scan -o "$out/pano"
"$sgnn" data generate --scenes 60 --seed 4 --voxel-size 0.04 --input-frames block:0.5 --no-scan -o "$out/block"
"$sgnn" data generate --scenes 60 --seed 5 --voxel-size 0.04 --ideal-sensor --input-frames random:0.3 --no-scan -o "$out/ideal"
echo "train with: sgnn train --config configs/default-v2.json --data $out/synth4 --data $out/pano --data $out/block --data $out/ideal -o RUN"
