#!/usr/bin/env bash
# Chooses the step of a training run to ship, on validation scenes only: exports each
# RUN/validated/step-N given (or RUN/checkpoints/step-N, e.g. the last step, which has no
# validation pass), evaluates it with `sgnn eval --rule $RULE` on VAL_DATA's val split, and writes
# OUT/choose_step.md with, per step, the training's own validation loss (32 fixed crops, from
# metrics.jsonl) and the surface metrics of what `complete` writes (blended-RULE) against the
# ground truth. The test split is never read.
#
#   scripts/choose_step.sh RUN VAL_DATA OUT STEP [STEP …]
#   e.g. scripts/choose_step.sh /work/runs/shipped/l4 /tmp/val4 /tmp/choose 26000 28000 30000
#
# $RULE: the completion rule (default: the one `complete` applies by default,
# runtime/src/bundle/completion_rule.rs DEFAULT_RULE; until 2026-12-18 (eeea863) that was gap:4, which
# the choose-step tables of v2 and v3 used). Binaries: $SGNN (default: the release build in
# $CARGO_TARGET_DIR or target/).
set -euo pipefail
run=${1:?usage: choose_step.sh RUN VAL_DATA OUT STEP [STEP …]}
val=${2:?usage: choose_step.sh RUN VAL_DATA OUT STEP [STEP …]}
out=${3:?usage: choose_step.sh RUN VAL_DATA OUT STEP [STEP …]}
shift 3
rule=${RULE:-gap:4|reach:0.5,conf:0.8|rise:1}
[ $# -gt 0 ] || { echo "choose_step.sh: name at least one step" >&2; exit 2; }
cd "$(dirname "$0")/.."
sgnn=${SGNN:-${CARGO_TARGET_DIR:-target}/release/sgnn}
[ -x "$sgnn" ] || { echo "choose_step.sh: no sgnn binary at $sgnn (cargo build --release -p sgnn, or set SGNN)" >&2; exit 2; }
mkdir -p "$out"
for step in "$@"; do
  dir=$(printf '%s/validated/step-%07d' "$run" "$step")
  [ -d "$dir" ] || dir=$(printf '%s/checkpoints/step-%07d' "$run" "$step")
  [ -d "$dir" ] || { echo "choose_step.sh: no step $step in $run/validated or $run/checkpoints (validated: $(ls "$run/validated" | tr '\n' ' '))" >&2; exit 2; }
  name=$(basename "$dir")
  if [ ! -f "$out/$name/eval/summary.md" ]; then
    rm -rf "$out/$name"
    "$sgnn" export "$dir" -o "$out/$name/bundle" > /dev/null
    "$sgnn" eval -m "$out/$name/bundle" --data "$val" --split val --rule "$rule" --renders 0 -o "$out/$name/eval" \
      > "$out/$name/eval.log" 2>&1
  fi
  echo "$name evaluated ($(grep -o '[0-9]* scenes in [0-9.]* s' "$out/$name/eval/summary.md" | head -1))"
done
python3 - "$run" "$out" "$rule" "$@" <<'PY' > "$out/choose_step.md.tmp"
import json, sys
run, out, rule, steps = sys.argv[1], sys.argv[2], sys.argv[3], [int(s) for s in sys.argv[4:]]
val_loss = {}
with open(f"{run}/metrics.jsonl") as f:
    for line in f:
        row = json.loads(line)
        if row.get("kind") == "val":
            val_loss[row["step"]] = row["loss"]

sys.path.insert(0, "scripts")  # run from the repository root (cd above)
from compare_evals import parse


def table(path, title_start):
    """{method: {column: cell}} of the first table of the summary whose title starts so."""
    for section in parse(path).values():
        for title, header, rows in section:
            if title.startswith(title_start):
                return {m: dict(zip(header[1:], cells)) for m, cells in rows.items()}
    raise SystemExit(f"no table '{title_start}' in {path}")

method = f"blended-{rule}"
cols = [("Chamfer-ℓ1", "surfaces", "Chamfer-ℓ1"), ("F@1", "surfaces", "F@1"),
        ("GT recovered", "surfaces", "GT surface recovered (≤ 1 voxel)"),
        ("invented > 2", "invented", "invented > 2"), ("completion precision", "invented", "completion precision"),
        ("unverifiable", "agreement", "unverifiable")]
print(f"# Choosing the step of `{run}` on validation scenes\n")
print(f"What `complete` writes by default (`{method}`), `sgnn eval --split val --rule '{rule}'`; validation loss from the run's own 32 fixed crops.\n")
print("| step | validation loss | " + " | ".join(c[0] for c in cols) + " |")
print("|---:|---:|" + "---:|" * len(cols))
for step in steps:
    md = f"{out}/step-{step:07d}/eval/summary.md"
    t = {"surfaces": table(md, "Surfaces against the ground truth"),
         "invented": table(md, "Invented surface against the ground truth"),
         "agreement": table(md, "Agreement with the scans")}
    loss = val_loss.get(step)
    cells = [t[k][method][h] for _, k, h in cols]
    print(f"| {step} | {loss:.3f} | " if loss is not None else f"| {step} | – | ", end="")
    print(" | ".join(cells) + " |")
PY
mv "$out/choose_step.md.tmp" "$out/choose_step.md"
cat "$out/choose_step.md"
