"""The mid-run table of training/README.md from this folder's v3-stepN.json and v4-stepN.json
(made by peek.sh: both runs' validated step N = 9000 and 10000, exported and evaluated with the default rule on the
4 seed-11 validation rooms, the kitchen's random half and its three contiguous 30 % blocks)."""
import json, os, statistics as st
HERE = os.path.dirname(os.path.abspath(__file__))
R = 'blended-gap:4|reach:0.5,conf:0.8'
for step, m in [(n, m) for n in [9000, 10000] for m in ['v3', 'v4']]:
    d = json.load(open(os.path.join(HERE, f'{m}-step{step}.json')))
    syn = [x for x in d['scenes'] if x['kind'] != 'real']
    real = [x for x in d['scenes'] if x['kind'] == 'real']
    kit = [x for x in real if 'block' not in x['scene']]
    blk = [x for x in real if 'block' in x['scene']]
    for k in ['sgnn', R]:
        f = lambda xs, g: st.mean(g(x) for x in xs)
        print(f"| {m} step {step}, {'raw' if k == 'sgnn' else 'default output'} "
              f"| {f(syn, lambda x: x['surface'][k]['recall_1']):.3f} "
              f"| {100 * f(syn, lambda x: x['invention'][k]['invented_2']):.1f} % "
              f"| {100 * f(syn, lambda x: x['invention'][k]['completion_precision']):.1f} % "
              f"| {100 * f(kit, lambda x: x['agreement'][k]['unverifiable']):.1f} % "
              f"| {100 * f(blk, lambda x: x['agreement'][k]['target_recovered']):.1f} % "
              f"| {100 * f(blk, lambda x: x['agreement'][k]['unverifiable']):.1f} % "
              f"| {100 * f(blk, lambda x: x['agreement'][k]['contradicted']):.2f} % |")
