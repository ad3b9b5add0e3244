"""The v3-vs-v4 tables of training/README.md from this folder's JSON files (made by run.sh:
`sgnn eval` of each model on the 6 seed-2 test rooms, the kitchen's random half and its three
contiguous 30 % blocks, default rule): both runs' validated models of step 25,000
(v3-step25000, v4-step25000) and their final checkpoints (v3 = models/default, v4), where
present. Per-scene means; `python3 compare.py`."""
import json, os, statistics as st
HERE = os.path.dirname(os.path.abspath(__file__))
R = 'blended-gap:4|reach:0.5,conf:0.8'
def table(runs):
    print("| model | GT recovered | invented > 2 | completion precision | Chamfer-ℓ1 | F@1 | kitchen unverifiable | kitchen kept | kitchen contradicted | blocks: target recovered | blocks: unverifiable | blocks: contradicted |")
    print("|---|" + "---:|" * 11)
    per = {}
    for name, d in runs:
        syn = [x for x in d['scenes'] if x['kind'] != 'real']
        kit = [x for x in d['scenes'] if x['kind'] == 'real' and 'block' not in x['scene']]
        blk = [x for x in d['scenes'] if x['kind'] == 'real' and 'block' in x['scene']]
        for k in ['sgnn', R]:
            f = lambda xs, g: st.mean(g(x) for x in xs)
            per[(name, k)] = [x['surface'][k]['recall_1'] for x in syn]
            print(f"| {name}, {'raw' if k == 'sgnn' else 'default output'} "
                  f"| {f(syn, lambda x: x['surface'][k]['recall_1']):.3f} "
                  f"| {100 * f(syn, lambda x: x['invention'][k]['invented_2']):.1f} % "
                  f"| {100 * f(syn, lambda x: x['invention'][k]['completion_precision']):.1f} % "
                  f"| {f(syn, lambda x: x['surface'][k]['chamfer_l1']):.3f} "
                  f"| {f(syn, lambda x: x['surface'][k]['f_score_1']):.3f} "
                  f"| {100 * f(kit, lambda x: x['agreement'][k]['unverifiable']):.1f} % "
                  f"| {100 * f(kit, lambda x: x['agreement'][k]['kept']):.1f} % "
                  f"| {100 * f(kit, lambda x: x['agreement'][k]['contradicted']):.2f} % "
                  f"| {100 * f(blk, lambda x: x['agreement'][k]['target_recovered']):.1f} % "
                  f"| {100 * f(blk, lambda x: x['agreement'][k]['unverifiable']):.1f} % "
                  f"| {100 * f(blk, lambda x: x['agreement'][k]['contradicted']):.2f} % |")
    if len(runs) == 2:
        a, b = runs[0][0], runs[1][0]
        for k in ['sgnn', R]:
            diffs = [y - x for x, y in zip(per[(a, k)], per[(b, k)])]
            print(f"\nGT recovered per room, {b} − {a} ({k}): " + ", ".join(f"{v:+.3f}" for v in diffs)
                  + f"; mean {st.mean(diffs):+.3f}, SD of {a}'s rooms {st.stdev(per[(a, k)]):.3f}")

    print("\n| model | GT recovered where the input observed | only the target | neither |")
    print("|---|---:|---:|---:|")
    for name, d in runs:
        syn = [x for x in d['scenes'] if x['kind'] != 'real']
        for k in ['sgnn', R]:
            cells = [st.mean(x['invention'][k]['truth_regions'][i]['recall_1'] for x in syn) for i in range(3)]
            print(f"| {name}, {'raw' if k == 'sgnn' else 'default output'} | " + " | ".join(f"{c:.3f}" for c in cells) + " |")


for pair in [('v3-step25000', 'v4-step25000'), ('v3', 'v4')]:
    if all(os.path.exists(os.path.join(HERE, f'{m}.json')) for m in pair):
        print(f"\n## {pair[0]} vs {pair[1]}\n")
        table([(m, json.load(open(os.path.join(HERE, f'{m}.json')))) for m in pair])
