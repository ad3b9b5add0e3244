#!/usr/bin/env bash
# The inverse of scripts/save_run.sh: recreates a resumable run folder RUN from SAVED.
#
# Usage:  scripts/restore_run.sh SAVED RUN
set -euo pipefail
saved=${1:?usage: restore_run.sh SAVED RUN}
run=${2:?usage: restore_run.sh SAVED RUN}
if [ -e "$run/latest.json" ]; then
  echo "restore_run.sh: $run already holds a run; remove it first" >&2
  exit 1
fi
mkdir -p "$run/checkpoints"
cp "$saved/config.json" "$saved/data.json" "$saved/latest.json" "$run/"
cp -r "$saved"/checkpoints/* "$run/checkpoints/"
gunzip -c "$saved/metrics.jsonl.gz" > "$run/metrics.jsonl"
[ -f "$saved/curves.png" ] && cp "$saved/curves.png" "$run/"
[ -d "$saved/validated" ] && cp -r "$saved/validated" "$run/"
echo "restored $run; resume with: sgnn train --config $run/config.json --data … -o $run --resume"
