#!/usr/bin/env python3
"""Steps of two training runs at equal training seconds (the budget issue 17 compares at).

    scripts/equal_seconds.py RUN_A RUN_B [--every 1000] > equal_seconds.md

Reads both runs' metrics.jsonl (the per-iteration `seconds` of every `train` line; their sum is
the `train_seconds` of a checkpoint's state.json) and prints, for every `--every`-th step of RUN_A
that RUN_A has a validated model for (RUN_A/validated/step-N), its cumulative training seconds,
the step RUN_B had reached after the same seconds, and RUN_B's validated step nearest below it:
the pair of models to export and compare (scripts/choose_step.sh, sgnn eval).
"""
import argparse
import bisect
import json
import os
import sys


def cumulative_seconds(run):
    """(steps, cumulative seconds after each step), in step order."""
    seconds = {}
    with open(os.path.join(run, "metrics.jsonl"), encoding="utf-8") as f:
        for line in f:
            line = line.strip()
            if not line:
                continue
            row = json.loads(line)
            if row.get("kind") == "train":
                seconds[row["step"]] = row["seconds"]
    steps = sorted(seconds)
    total, out = 0.0, []
    for s in steps:
        total += seconds[s]
        out.append(total)
    return steps, out


def validated_steps(run):
    d = os.path.join(run, "validated")
    if not os.path.isdir(d):
        return []
    return sorted(int(n.split("-")[1]) for n in os.listdir(d) if n.startswith("step-"))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_a")
    ap.add_argument("run_b")
    ap.add_argument("--every", type=int, default=1000, help="RUN_A steps to list (multiples of this)")
    args = ap.parse_args()
    (steps_a, secs_a), (steps_b, secs_b) = cumulative_seconds(args.run_a), cumulative_seconds(args.run_b)
    if not steps_a or not steps_b:
        sys.exit("equal_seconds.py: a run has no train lines in its metrics.jsonl")
    val_a, val_b = set(validated_steps(args.run_a)), validated_steps(args.run_b)
    name_a, name_b = os.path.basename(os.path.normpath(args.run_a)), os.path.basename(os.path.normpath(args.run_b))
    print(f"# Equal training seconds: `{name_a}` and `{name_b}`\n")
    print(f"| {name_a} step | training s | {name_b} step at the same s | {name_b} validated step below |")
    print("|---:|---:|---:|---:|")
    for step, sec in zip(steps_a, secs_a):
        if step % args.every or (val_a and step not in val_a):
            continue
        i = bisect.bisect_left(secs_b, sec)
        if i >= len(secs_b):
            other, below = f"> {steps_b[-1]} (run B ends at {secs_b[-1]:.0f} s)", "–"
        else:
            other = str(steps_b[i])
            below = str(max((v for v in val_b if v <= steps_b[i]), default="–"))
        print(f"| {step} | {sec:.0f} | {other} | {below} |")


if __name__ == "__main__":
    main()
