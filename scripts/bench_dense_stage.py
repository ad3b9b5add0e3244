#!/usr/bin/env python3
"""The dense coarse stage of a bundle through onnxruntime, on the inputs that
runtime/benches/dense_stage.rs (tract, at 1 and 2 threads) wrote, at 1 and 2 intra-op threads; compares the
outputs with tract's and prints one Markdown table with the tract / onnxruntime ratios.

    python bench_dense_stage.py BUNDLE OUT_DIR TRACT_JSONL

Driven by scripts/bench_dense_stage.sh (which runs the tract side first)."""
import json
import os
import statistics
import sys
import time

import numpy as np
import onnxruntime as ort


def main():
    bundle, out, tract_jsonl = sys.argv[1:4]
    reps = int(os.environ.get("REPS", "10"))
    manifest = json.load(open(os.path.join(bundle, "manifest.json")))
    names = manifest["dense"]["outputs"]
    onnx_path = os.path.join(bundle, "dense.onnx")
    lines = [json.loads(l) for l in open(tract_jsonl) if l.startswith("{")]
    # One line per grid and tract thread count (1 and 2), in grid order.
    tract, by_grid = [], {}
    for t in lines:
        key = tuple(t["grid"])
        if key not in by_grid:
            by_grid[key] = t
            tract.append(t)
        by_grid[key][f"tract{t.get('threads', 1)}_ms"] = t["median_ms"]
    rows = []
    for t in tract:
        g, c = t["grid"], t["channels"]
        tag = "_".join(map(str, g))
        x = np.fromfile(os.path.join(out, f"input_{tag}.f32"), dtype="<f4").reshape(1, c, *g)
        row = {"grid": g, "channels": c, "tract_ms": t.get("tract1_ms", t["median_ms"]),
               "tract2_ms": t.get("tract2_ms"), "tract_first_s": t["first_run_s"]}
        for threads in (1, 2):
            so = ort.SessionOptions()
            so.intra_op_num_threads = threads
            so.inter_op_num_threads = 1
            sess = ort.InferenceSession(onnx_path, so, providers=["CPUExecutionProvider"])
            feed = {sess.get_inputs()[0].name: x}
            outs = sess.run(names, feed)
            ms = []
            for _ in range(reps):
                t0 = time.perf_counter()
                sess.run(names, feed)
                ms.append((time.perf_counter() - t0) * 1e3)
            row[f"ort{threads}_ms"] = statistics.median(ms)
            if threads == 1:
                diff = 0.0
                for name, o in zip(names, outs):
                    ref = np.fromfile(os.path.join(out, f"tract_{tag}_{name}.f32"), dtype="<f4")
                    if ref.size != o.size:
                        sys.exit(f"{name} at {g}: tract has {ref.size} values, onnxruntime {o.size}")
                    diff = max(diff, float(np.abs(ref - o.reshape(-1)).max()))
                row["max_abs_diff"] = diff
        rows.append(row)
    print(f"onnxruntime {ort.__version__}, numpy {np.__version__}, load average {os.getloadavg()[0]:.2f}, "
          f"{reps} timed runs after one warm-up (medians)\n")
    print("| coarse grid (C×X×Y×Z) | tract 1 thread ms | tract 2 threads ms | onnxruntime 1 thread ms | onnxruntime 2 threads ms "
          "| tract ÷ ort (1 thread) | tract ÷ ort (2 threads) | max abs diff | tract plan optimisation + first run s |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        g = "×".join(map(str, [r["channels"], *r["grid"]]))
        t2 = r["tract2_ms"]
        t2_cell, ratio2 = (f"{t2:.2f}", f"{t2 / r['ort2_ms']:.2f}") if t2 is not None else ("–", "–")
        print(f"| {g} | {r['tract_ms']:.2f} | {t2_cell} | {r['ort1_ms']:.2f} | {r['ort2_ms']:.2f} | "
              f"{r['tract_ms'] / r['ort1_ms']:.2f} | {ratio2} | "
              f"{r['max_abs_diff']:.1e} | {r['tract_first_s']:.3f} |")

if __name__ == "__main__":
    main()
