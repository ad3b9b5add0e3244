#!/usr/bin/env bash
# How the files here were made (2026-12-22, release binary of 24c0a5a, beside the v4 run's training):
# /tmp/v3peek holds the v3 run's config.json, data.json and validated/step-N, taken from git
# (`git show 60e5b33:training/default-v2-l3/...`); /work/run-v4 is the v4 run in progress
# (training/README.md). /tmp/val11 = `sgnn data generate --scenes 8 --seed 11 --voxel-size 0.04
# --split val --no-scan` (its first 4 rooms); /tmp/kitchen4* = `sgnn data real` of the kitchen
# (random half; `--input-frames block:0.3@S`, S = 0, 1, 2).
set -euo pipefail
S=/var/tmp/sgnn-release; s=${1:?step}; cd /work/main
mkdir -p /tmp/v4peek/validated
cp /work/run-v4/config.json /work/run-v4/data.json /tmp/v4peek/; cp -r /work/run-v4/validated/step-$s /tmp/v4peek/validated/
for m in v3 v4; do
  $S export /tmp/${m}peek/validated/step-$s -o /tmp/${m}peek/model-$s
  $S eval -m /tmp/${m}peek/model-$s --data /tmp/val11 --split val --real /tmp/kitchen4 --real /tmp/kitchen4-block30-0 --real /tmp/kitchen4-block30-1 --real /tmp/kitchen4-block30-2 --rule 'gap:4|reach:0.5,conf:0.8' -o /tmp/${m}peek/eval-$s > /tmp/${m}peek/eval-$s.log 2>&1
  date
done
echo done
