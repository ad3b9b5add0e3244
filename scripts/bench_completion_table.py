#!/usr/bin/env python3
"""Markdown table from `sgnn-infer complete --summary-json` files (scripts/bench_completion.sh).

    python3 bench_completion_table.py NAME=MODE=SUMMARY.json ..."""
import json
import sys

rows = []
stage_names = []
for spec in sys.argv[1:]:
    name, mode, path = spec.split("=", 2)
    s = json.load(open(path))
    stages = {st["stage"]: st["seconds"] for st in s["stages"]}
    for n in stages:
        if n not in stage_names:
            stage_names.append(n)
    rows.append((name, mode, s, stages))

head = ["scene", "output voxel", "mode", "grid", "input sites", "fusion s", "kernel maps s"] + [f"{n} s" for n in stage_names] + [
    "network s", "blend s", "mesh s", "total s", "predicted voxels", "triangles", "observed / completed m²", "peak RSS MiB"]
print("| " + " | ".join(head) + " |")
print("|" + "|".join(["---"] * 3 + ["---:"] * (len(head) - 3)) + "|")
for name, mode, s, stages in rows:
    voxel = s.get("voxel_size_m")
    cells = [name, f"{voxel * 100:.0f} cm" if voxel else "model's", "whole scene" if mode == "whole" else f"--chunk {mode}",
             "×".join(map(str, s["dims"])),
             f"{s['input_sites']:,}", f"{s['seconds_input']:.2f}", f"{s['kernel_maps']['build_seconds']:.2f}"]
    cells += [f"{stages[n]:.2f}" if n in stages else "–" for n in stage_names]
    areas = f"{s['observed_area_m2']:.1f} / {s['completed_area_m2']:.1f}" if "observed_area_m2" in s else "–"
    cells += [f"{s['seconds_network']:.2f}", f"{s.get('seconds_blend', 0.0):.2f}", f"{s['seconds_mesh']:.2f}", f"{s['seconds']:.2f}",
              f"{s['predicted_voxels']:,}", f"{s['triangles']:,}", areas, f"{s['peak_rss_bytes'] / 2**20:.0f}"]
    print("| " + " | ".join(cells) + " |")
print()
print("Fusion: the scan's frames fused at the model's voxel size and, for a finer output voxel, at that one too, "
      "from one decoding of each frame (inside `input`); kernel-map build "
      "time is part of the stage times; threads: " + ", ".join(sorted({str(s['threads']) for _, _, s, _ in rows})) + ".")
