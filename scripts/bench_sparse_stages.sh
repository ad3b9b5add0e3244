#!/usr/bin/env bash
# The whole SG-NN network of a bundle on one scene: ours (runtime/benches/sparse_stages.rs, the
# runtime's executor) vs the same layer plan in PyTorch (scripts/sparse_plan_torch.py: gather →
# mm → index_add_, the dense stage through onnxruntime), same input sites, 1 and 2 threads, in
# one run; the PyTorch run also checks every level's sites and values against ours. The table
# goes to standard output and scripts/bench_sparse_stages.last.md.
#
#   scripts/bench_sparse_stages.sh BUNDLE SCENE.tsdf
# Env: REPS=3 timed runs after one warm-up (medians); CARGO_TARGET_DIR; TABLE_OUT=FILE.
# Uses .venv-peers (made by scripts/bench_sparse_conv.sh: torch 2.15.0); adds onnxruntime 1.31.1.
set -euo pipefail
HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
ROOT=$(dirname "$HERE")
bundle=$(realpath "${1:?usage: bench_sparse_stages.sh BUNDLE SCENE.tsdf}")
scene=$(realpath "${2:?usage: bench_sparse_stages.sh BUNDLE SCENE.tsdf}")
TARGET=${CARGO_TARGET_DIR:-$ROOT/target}
OUT=$TARGET/bench_sparse_stages
TABLE_OUT=${TABLE_OUT:-$HERE/bench_sparse_stages.last.md}
VENV=$ROOT/.venv-peers
mkdir -p "$OUT"
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q numpy torch==2.15.0
fi
"$VENV/bin/python" -c "import onnxruntime" 2>/dev/null || "$VENV/bin/pip" install -q onnxruntime==1.31.1
cd "$ROOT"
cargo bench -q -p sgnn-runtime --bench sparse_stages --no-run
: > "$OUT/results.jsonl"
for t in 1 2; do
  RAYON_NUM_THREADS=$t MATMUL_NUM_THREADS=1 cargo bench -q -p sgnn-runtime --bench sparse_stages -- "$bundle" "$scene" "$OUT" \
    | tee -a "$OUT/results.jsonl"
done
"$VENV/bin/python" "$HERE/sparse_plan_torch.py" "$bundle" "$OUT" --threads 1 2 | tee -a "$OUT/results.jsonl"
{
  echo "# Whole network: sgnn-runtime vs PyTorch ($(date -u +%F), $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs))"
  echo
  echo "Bundle: $bundle; scene: $scene"
  echo
  python3 - "$OUT/results.jsonl" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.startswith("{")]
ours = {r["threads"]: r for r in rows if r["runtime"] == "sgnn-runtime"}
names = [s["stage"] for s in rows[0]["stages"]]
r0 = rows[0]
print(f"Input: {r0['input_sites']:,} sites on a {'×'.join(map(str, r0['dims']))} grid; sites per level "
      + ", ".join(f"{l['level']}: {l['sites']:,}" for l in r0["levels"]) + f"; surface {r0['surface_sites']:,}.\n")
print("| implementation | threads | " + " | ".join(f"{n} s" for n in names) + " | total s | ÷ ours (same threads) |")
print("|---|---:|" + "---:|" * (len(names) + 2))
for r in rows:
    st = {s["stage"]: s["seconds"] for s in r["stages"]}
    ratio = r["total_seconds"] / ours[r["threads"]]["total_seconds"] if r["threads"] in ours else float("nan")
    print(f"| {r['runtime']} | {r['threads']} | " + " | ".join(f"{st[n]:.3f}" if n in st else "–" for n in names)
          + f" | {r['total_seconds']:.3f} | {ratio:.2f} |")
print()
for r in rows:
    if "checks" in r:
        parts = []
        for k, c in r["checks"].items():
            same = "identical sites" if c["sites"] == c["runtime_sites"] == c["common"] else f"{c['common']:,} common of {c['sites']:,} / {c['runtime_sites']:,}"
            diffs = ", ".join(f"{n[len('max_abs_diff_'):]} {v:.1e}" for n, v in c.items() if n.startswith("max_abs_diff_"))
            parts.append(f"{k}: {same}, max |Δ| {diffs}")
        print(f"Agreement with ours ({r['threads']} thread{'s' if r['threads'] > 1 else ''}): " + "; ".join(parts) + ".")
        print()
k = r0["kernel_maps"]
print(f"Ours: {k['built']} kernel maps built ({k['build_seconds']:.3f} s at {r0['threads']} thread, inside the stage times), {k['reused']} reuses; "
      f"PyTorch builds its maps by sort + searchsorted, also inside its stage times. Medians of {r0['reps']} runs after one warm-up.")
PY
} | tee "$TABLE_OUT"
