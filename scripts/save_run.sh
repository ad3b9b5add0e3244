#!/usr/bin/env bash
# Copies what a training run needs to resume — config.json, data.json, latest.json, the newest
# checkpoint and metrics.jsonl (gzipped), and validated/ (the model of every validation step) —
# from RUN to DEST (e.g. a folder in this repository, so that a long run survives a fresh machine). Restore with scripts/restore_run.sh DEST RUN,
# then `sgnn train … -o RUN --resume` on the same data (data.json's fingerprint is checked).
#
# Usage:  scripts/save_run.sh RUN DEST
set -euo pipefail
run=${1:?usage: save_run.sh RUN DEST}
dest=${2:?usage: save_run.sh RUN DEST}
latest=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['checkpoint'])" "$run/latest.json")
tmp=$(mktemp -d "${dest%/}.XXXXXX")
mkdir -p "$tmp/checkpoints"
cp "$run/config.json" "$run/data.json" "$run/latest.json" "$tmp/"
cp -r "$run/checkpoints/$latest" "$tmp/checkpoints/"
# The run may still be writing: keep a snapshot of whole lines only.
python3 -c "import sys; d=open(sys.argv[1],'rb').read(); sys.stdout.buffer.write(d[:d.rfind(b'\\n')+1])" "$run/metrics.jsonl" | gzip -9 > "$tmp/metrics.jsonl.gz"
[ -f "$run/curves.png" ] && cp "$run/curves.png" "$tmp/"
# The models of the validation steps (the candidates for the shipped step), without optimizer.
if [ -d "$run/validated" ]; then
  cp -r "$run/validated" "$tmp/"
fi
rm -rf "$dest" && mv "$tmp" "$dest"
echo "saved $run at $latest to $dest ($(du -sh "$dest" | cut -f1))"
