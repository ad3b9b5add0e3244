#!/usr/bin/env bash
# How this folder's evaluation was made (2026-12-25, the dev-profile `sgnn` of the commit that
# added the Poisson trims and the rule cut, 2-core dev machine, models/default = v3 with its
# calibrated acceptance; open3d 0.20.0 from PyPI in a venv, which needs Debian's libusb-1.0-0).
# Data: the kitchen pairs of docs/results/acceptance/run.sh, and its contiguous 30 % blocks:
#   sgnn data real ../shared/data/7scenes-redkitchen -o /var/tmp/kitchen4-block30-S --voxel-size 0.04 \
#     --input-frames block:0.3@S --gravity ../shared/data/7scenes-redkitchen/gravity-direction.txt   (S = 0, 1, 2)
set -euo pipefail
R='gap:4|reach:0.5,conf:0.8|rise:1'
sgnn eval -m models/default --real /var/tmp/kitchen4 --real /var/tmp/kitchen4-block30-0 \
  --real /var/tmp/kitchen4-block30-1 --real /var/tmp/kitchen4-block30-2 \
  --poisson /var/tmp/venv-o3d/bin/python --rule "$R" --min-precision 0.9 --renders 0 -o /var/tmp/ev-kitchen-poisson
