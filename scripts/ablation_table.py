#!/usr/bin/env python3
"""One Markdown table over several `sgnn eval` outputs (scripts/run_ablations.sh): per run, the
SG-NN model's ℓ1 metrics against the target scans and the ground truth, the share of the GT
surface it recovers, and the kitchen's ℓ1 — means over scenes, as in each run's summary.md —
a second table with the invention metrics (area-weighted invented surface and completion
precision against the GT, and the kitchen's agreement with its target scan; "–" for runs
evaluated before those metrics existed), and what each run trained on (the run's data.json beside EVAL_DIR: room generator version and
fingerprint; "not recorded" for runs from before data.json existed).
Fails if the runs were evaluated on different scenes (names or input site counts differ).

    python3 ablation_table.py NAME=EVAL_DIR ..."""
import json
import os
import sys


def mean(v):
    v = [x for x in v if x is not None]
    return sum(v) / len(v) if v else None


def _dig(o, keys):
    for k in keys:
        if not isinstance(o, dict) or k not in o:
            return None
        o = o[k]
    return o


def fmt(v):
    return "–" if v is None else f"{v:.3f}"


def training_data(eval_dir):
    """`v2 · 1a2b3c4d` per source of the run that EVAL_DIR evaluates (RUN/eval → RUN/data.json)."""
    try:
        sources = json.load(open(os.path.join(os.path.dirname(os.path.abspath(eval_dir)), "data.json")))
    except (OSError, ValueError):
        return "not recorded"
    return " + ".join(f"{'v' + str(s['room_generator_version']) if s.get('room_generator_version') else s.get('kind', '?')} · {s['fingerprint'][:8]}"
                      for s in sources) or "not recorded"


rows = []
invention_rows = []
scene_sets = {}
for spec in sys.argv[1:]:
    name, path = spec.split("=", 1)
    scenes = json.load(open(f"{path}/summary.json"))["scenes"]
    # Names alone are not enough: a regenerated test set keeps them. The input's site count is
    # deterministic for the input, so it tells two versions of a scene apart.
    scene_sets[name] = sorted((s["kind"], s["scene"], s.get("input_sites")) for s in scenes)
    syn = [s for s in scenes if s["kind"] == "synthetic"]
    real = [s for s in scenes if s["kind"] == "real"]
    get = lambda ss, *keys: mean([_dig(s, keys) for s in ss])
    rows.append([name, training_data(path), len(syn)] + [get(syn, "vs_target", "sgnn", r) for r in ("entire", "unobserved", "near_reference", "near_predicted")]
                + [get(syn, "vs_ground_truth", "sgnn", "unobserved"), get(syn, "vs_ground_truth_all", "sgnn", "unobserved"),
                   get(syn, "surface", "sgnn", "chamfer_l1"), get(syn, "surface", "sgnn", "accuracy"),
                   get(syn, "surface", "sgnn", "completeness"), get(syn, "surface", "sgnn", "recall_1"), get(real, "vs_target", "sgnn", "unobserved"),
                   get(real, "vs_target", "sgnn", "entire")])
    invention_rows.append([name, get(syn, "invention", "sgnn", "invented_2"), get(syn, "invention", "sgnn", "completion_precision"),
                           get(syn, "invention", "sgnn", "f_score_1"), get(syn, "invention", "sgnn", "recall_1"),
                           get(real, "agreement", "sgnn", "kept"), get(real, "agreement", "sgnn", "contradicted"),
                           get(real, "agreement", "sgnn", "unverifiable"), get(real, "agreement", "sgnn", "area_ratio")])



# Rows are comparable only over the same scenes (a changed TEST_DATA or KITCHEN_PAIR would mix them).
first = next(iter(scene_sets.values()), [])
for name, names in scene_sets.items():
    if names != first:
        sys.exit(f"ablation_table.py: {name} was evaluated on other scenes (names or input site counts) than {next(iter(scene_sets))}")

print("| run | trained on | synthetic scenes | ℓ1 vs target: entire | unobserved | near target | near predicted | ℓ1 vs GT: unobserved "
      "| ℓ1 vs GT, whole box: unobserved | Chamfer-ℓ1 vs GT | accuracy | completeness | GT surface recovered | kitchen ℓ1: unobserved | kitchen: entire |")
print("|---|---|---:|" + "---:|" * 12)
for r in rows:
    print(f"| {r[0]} | {r[1]} | {r[2]} | " + " | ".join(fmt(v) for v in r[3:]) + " |")


def pct(v):
    return "–" if v is None else f"{100 * v:.1f} %"


print()
print("| run | invented (> 2 voxels from GT) | completion precision | F@1 (area) | GT surface recovered (area, ≤ 1) "
      "| kitchen: kept | contradicted | unverifiable | output / target area |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
for r in invention_rows:
    print(f"| {r[0]} | {pct(r[1])} | {pct(r[2])} | {fmt(r[3])} | {fmt(r[4])} | {pct(r[5])} | {pct(r[6])} | {pct(r[7])} | {fmt(r[8])} |")
