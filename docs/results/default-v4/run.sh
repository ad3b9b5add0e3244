#!/usr/bin/env bash
# How v3.json / v4.json (and the .md beside them) were made (2026-12-22, release binary of 24c0a5a,
# 2-core dev machine): /tmp/test6 = `sgnn data generate --scenes 6 --seed 2 --voxel-size 0.04
# --split test`; /tmp/kitchen4* = `sgnn data real ../shared/data/7scenes-redkitchen --voxel-size
# 0.04 --gravity …/gravity-direction.txt` (a random half of the frames; `--input-frames
# block:0.3@S`, S = 0, 1, 2). Models: v3 = models/default; v4 = `sgnn export
# RUN/checkpoints/step-0027300` of the run in training/README.md; *-step25000 = `sgnn export` of
# each run's validated/step-0025000 (v3's from git: 60e5b33:training/default-v2-l3/validated/,
# with that folder's config.json and data.json). Usage: run.sh MODEL OUT; OUT/summary.json → NAME.json.
set -euo pipefail
m=${1:?model}; out=${2:?out}
sgnn eval -m "$m" --data /tmp/test6 --split test --real /tmp/kitchen4 --real /tmp/kitchen4-block30-0 \
  --real /tmp/kitchen4-block30-1 --real /tmp/kitchen4-block30-2 --rule 'gap:4|reach:0.5,conf:0.8' -o "$out"
