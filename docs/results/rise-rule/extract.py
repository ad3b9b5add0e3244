"""Per-method means of `sgnn eval` summary.json files (this folder's): python3 extract.py NAME=FILE.json …"""
import json,sys,statistics as st
def mean(x):
    x=[v for v in x if v is not None]; return st.mean(x) if x else float('nan')
for arg in sys.argv[1:]:
    name,path=arg.split('=',1)
    s=json.load(open(path))
    syn=[x for x in s['scenes'] if x['kind']!='real']; kit=[x for x in s['scenes'] if x['kind']=='real']
    methods=[m for m in syn[0]['surface'] if m.startswith('blended') or m in ('input','target')] if syn else list(kit[0]['agreement'])
    print(f"== {name} ({len(syn)} synthetic, {len(kit)} real, {s['seconds']:.0f} s)")
    for m in methods:
        if syn:
            rec=mean(x['surface'][m]['recall_1'] for x in syn)
            inv=mean(x['invention'][m]['invented_2'] for x in syn)
            pre=mean(x['invention'][m]['completion_precision'] for x in syn)
            acc=mean(x['surface'][m]['accuracy'] for x in syn)
            ch=mean(x['surface'][m]['chamfer_l1'] for x in syn)
            f1=mean(x['surface'][m]['f_score_1'] for x in syn)
            fac=[mean(x['invention'][m]['unseen_truth_facing'][k]['recall_1'] if 'unseen_truth_facing' in x['invention'][m] else None for x in syn) for k in range(3)]
            ul1=mean(x['vs_ground_truth'][m]['unobserved'] if isinstance(x['vs_ground_truth'].get(m),dict) else None for x in syn)
            line=f"{m[:40]:40s} GT {rec:.3f} inv2 {100*inv:4.1f}% prec {100*pre:4.1f}% acc {acc:.2f} ch {ch:.3f} F1 {f1:.3f} l1u {ul1:.3f} facing u/d/s {fac[0]:.3f}/{fac[1]:.3f}/{fac[2]:.3f}"
        else:
            line=f"{m[:40]:40s}"
        if kit and m in kit[0]['agreement']:
            a=lambda k: mean(x['agreement'][m][k] for x in kit)
            tag='kitchen' if len(kit)==1 else f'mean of {len(kit)} real'
            line+=f" | {tag}: unverif {100*a('unverifiable'):.1f}% kept {100*a('kept'):.1f}% contra {100*a('contradicted'):.2f}% target rec {100*a('target_recovered'):.1f}% area {a('area_m2'):.1f}"
        print(line)
