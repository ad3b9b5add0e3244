#!/usr/bin/env bash
# Training cost on this machine: seconds per iteration, its phases (crop sampling, forward +
# losses, backward, optimizer), the share inside the runtime's sparse-convolution kernels and
# kernel-map builds, and peak RSS (/usr/bin/time -v), for
#   cpu, trained     N iterations resumed from RUN's latest checkpoint (a copy; RUN is untouched)
#   cpu, untrained   N iterations from scratch with every level on from the start
#   paper, untrained the same for the paper preset (2 cm, 64×64×128 crops, batch 8) on scenes
#                    generated at 2 cm for the purpose
# and prints a Markdown table (also scripts/bench_training.last.md). An untrained model keeps
# different site counts than a trained one, so the trained row is the one to quote for the CPU
# default.
#
#   scripts/bench_training.sh RUN DATA          (DATA: the run's synthetic dataset)
# Env: N=20 iterations per row; SKIP_PAPER=1; CARGO_TARGET_DIR; TABLE_OUT=FILE;
#      SGNN_BIN=PATH runs that sgnn binary instead of building the dev one (an A/B of two builds
#      on the same checkpoint: run the script once per binary, back to back).
set -euo pipefail
HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
ROOT=$(dirname "$HERE")
run=$(realpath "${1:?usage: bench_training.sh RUN DATA}")
data=$(realpath "${2:?usage: bench_training.sh RUN DATA}")
N=${N:-20}
TARGET=${CARGO_TARGET_DIR:-$ROOT/target}
OUT=$TARGET/bench_training
TABLE_OUT=${TABLE_OUT:-$HERE/bench_training.last.md}
rm -rf "$OUT" && mkdir -p "$OUT"
cd "$ROOT"
if [ -n "${SGNN_BIN:-}" ]; then
  sgnn=$(realpath "$SGNN_BIN")
else
  cargo build -q --bin sgnn
  sgnn=$TARGET/debug/sgnn
fi

# cpu, trained: a copy of the latest checkpoint, N more iterations, no validation.
step=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['step'])" "$run/latest.json")
ckpt=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['checkpoint'])" "$run/latest.json")
mkdir -p "$OUT/trained/checkpoints"
cp -r "$run/checkpoints/$ckpt" "$OUT/trained/checkpoints/"
cp "$run/latest.json" "$run/metrics.jsonl" "$OUT/trained/"
python3 - "$run/config.json" "$OUT/trained/config.json" "$((step + N))" <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))
c.update(iterations=int(sys.argv[3]), validate_every=0, checkpoint_every=100000)
json.dump(c, open(sys.argv[2], "w"), indent=2)
PY
/usr/bin/time -v -o "$OUT/trained.time" "$sgnn" train --config "$OUT/trained/config.json" --data "$data" \
  -o "$OUT/trained" --resume > "$OUT/trained.log"

untrained() { # name preset data
  echo "{\"iterations\": $N, \"schedule\": {\"level_iterations\": 0, \"fade\": 0}, \"validate_every\": 0, \"checkpoint_every\": 100000}" \
    > "$OUT/$1.json"
  /usr/bin/time -v -o "$OUT/$1.time" "$sgnn" train --preset "$2" --config "$OUT/$1.json" --data "$3" -o "$OUT/$1" > "$OUT/$1.log"
}
untrained cpu-untrained cpu "$data"
rows=("cpu (4 cm, 32×32×64, batch 4), trained step $step=$OUT/trained=$OUT/trained.time=$N"
      "cpu, untrained, every level on=$OUT/cpu-untrained=$OUT/cpu-untrained.time=$N")
if [ -z "${SKIP_PAPER:-}" ]; then
  "$sgnn" data generate --scenes 2 --seed 7 --voxel-size 0.02 --frames 60 --split train --no-scan -o "$OUT/data-2cm" > /dev/null
  untrained paper-untrained paper "$OUT/data-2cm"
  rows+=("paper (2 cm, 64×64×128, batch 8), untrained, every level on=$OUT/paper-untrained=$OUT/paper-untrained.time=$N")
fi
{
  echo "# Training cost ($(date -u +%F), $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), load average $(cut -d' ' -f1 /proc/loadavg) at the end)"
  echo
  python3 - "${rows[@]}" <<'PY'
import json, re, sys
print("| configuration | s/it (mean of last N) | it/s | data s | forward + loss s | backward s | optimizer s | sparse kernels s (share) | kernel maps s (share) | peak RSS MiB |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
for spec in sys.argv[1:]:
    name, run, timef, n = spec.rsplit("=", 3)
    lines = [json.loads(l) for l in open(f"{run}/metrics.jsonl") if '"train"' in l][-int(n):]
    mean = lambda f: sum(f(l) for l in lines) / len(lines)
    s = mean(lambda l: l["seconds"])
    ph = [mean(lambda l, i=i: l["phases"][i]) for i in range(4)]
    k, m = mean(lambda l: l.get("sparse_kernels", 0.0)), mean(lambda l: l.get("kernel_maps", 0.0))
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", open(timef).read()).group(1)) / 1024
    print(f"| {name} | {s:.2f} | {1 / s:.2f} | {ph[0]:.3f} | {ph[1]:.2f} | {ph[2]:.2f} | {ph[3]:.3f} | {k:.2f} ({100 * k / s:.0f} %) | {m:.3f} ({100 * m / s:.0f} %) | {rss:.0f} |")
print()
print("Sparse kernels: the runtime's gather-GEMM-scatter forward, input gradient and weight gradient, "
      "timed inside the burn op; the rest of forward + backward is the dense U-Net (burn conv3d), the "
      "burn glue (batch norm, row gathers, heads) and the losses. Peak RSS includes the loaded dataset.")
PY
} | tee "$TABLE_OUT"
