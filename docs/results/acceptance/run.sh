#!/usr/bin/env bash
# How this folder's results were made (2026-12-25, the dev-profile `sgnn` of the commit that added
# the calibrated acceptance, 2-core dev machine, models/default = v3). Data:
#   sgnn data generate --scenes 12 --seed 11 --voxel-size 0.04 --split val --no-scan -o /var/tmp/val11   (74 s)
#   sgnn data generate --scenes 6 --seed 2 --voxel-size 0.04 --split test --no-scan -o /var/tmp/test6
#   sgnn data real ../shared/data/7scenes-redkitchen -o /var/tmp/kitchen4 --voxel-size 0.04 \
#     --gravity ../shared/data/7scenes-redkitchen/gravity-direction.txt     (a random half of the frames)
# acceptance.{md,json}: the shipped fit (58 s); validation-seed11.*: the choice of the default (with
# the first fit); test-6-rooms.*: the check on held-out rooms with the shipped fit.
set -euo pipefail
R='gap:4|reach:0.5,conf:0.8|rise:1'
cp -r models/default /var/tmp/m-acc
# The first fit (unpruned completions only; its report is in git history), then the shipped one,
# also on the default rule's completions (chosen by the 2-fold cross-validated AUROC on the rule's
# voxels: 0.842 against 0.832, unpruned unchanged):
sgnn calibrate --acceptance --apply -m /var/tmp/m-acc --data /var/tmp/val11 --split val -o /var/tmp/acc1
sgnn calibrate --acceptance --apply --rule "$R" -m models/default --data /var/tmp/val11 --split val -o /var/tmp/acc2
sgnn eval -m /var/tmp/m-acc --data /var/tmp/val11 --split val --real /var/tmp/kitchen4 --rule "$R" \
  --min-precision 0.85 --min-precision 0.9 --min-precision 0.95 --renders 0 -o /var/tmp/ev-val11
sgnn eval -m /var/tmp/m-acc --data /var/tmp/test6 --split test --rule "$R" --min-precision 0.8 \
  --min-precision 0.9 --renders 0 -o /var/tmp/ev-test6
