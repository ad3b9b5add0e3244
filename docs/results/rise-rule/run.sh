#!/usr/bin/env bash
# How this folder's evaluations were made (2026-12-22, the dev-profile `sgnn` of the commit that
# added the rise term, 2-core dev machine, models/default = v3). Data:
#   sgnn data generate --scenes 8 --seed 11 --voxel-size 0.04 --split val --no-scan -o /tmp/val11
#   sgnn data generate --scenes 6 --seed 2 --voxel-size 0.04 --split test -o /tmp/test6
#   sgnn data real ../shared/data/7scenes-redkitchen -o /tmp/kitchen4 --voxel-size 0.04 \
#     --gravity ../shared/data/7scenes-redkitchen/gravity-direction.txt     (a random half of the frames)
#   … the same with --input-frames block:0.3@S -o /tmp/kitchen4-block30-S, S = 0, 1, 2
# Then OUT/summary.{json,md} → validation-seed11.*, test-6-rooms.*, kitchen-blocks.*;
# `python3 extract.py NAME=FILE.json …` prints the per-method means quoted in
# docs/completion-rules.md#the-rise-term-a-wall-seen-low-continues-to-the-ceiling.
set -euo pipefail
r0='gap:4|reach:0.5,conf:0.8'
sgnn eval -m models/default --data /tmp/val11 --split val --real /tmp/kitchen4 --rule "$r0" \
  --rule "$r0|rise:1" --rule "$r0|rise:1.5" --rule "$r0|rise:1.5,conf:0.8" -o /tmp/ev-val-rise
sgnn eval -m models/default --data /tmp/test6 --split test --rule "$r0" --rule "$r0|rise:1" -o /tmp/ev-test-rise
sgnn eval -m models/default --real /tmp/kitchen4-block30-0 --real /tmp/kitchen4-block30-1 \
  --real /tmp/kitchen4-block30-2 --rule "$r0" --rule "$r0|rise:1" -o /tmp/ev-blocks-rise
