"""The table of docs/ablations.md#partial-coverage-scans from this folder's eval-*.json and blocks-*.json."""
import json,os,statistics as st
HERE=os.path.dirname(os.path.abspath(__file__))
R='blended-gap:4|reach:0.5,conf:0.8'
def mean(x): 
    x=[v for v in x if v is not None]; return st.mean(x) if x else float('nan')
for r in ['base','partial','m05p']:
    try:
        s=json.load(open(os.path.join(HERE,f'eval-{r}.json'))); b=json.load(open(os.path.join(HERE,f'blocks-{r}.json')))
    except Exception as e:
        print(r,'missing',e); continue
    syn=[x for x in s['scenes'] if x['kind']!='real']; kit=[x for x in s['scenes'] if x['kind']=='real']
    blk=b['scenes']
    for m in ['sgnn','blended',R]:
        rec=mean(x['surface'][m]['recall_1'] for x in syn)
        inv=mean(x['invention'][m]['invented_2'] for x in syn)
        pre=mean(x['invention'][m]['completion_precision'] for x in syn)
        acc=mean(x['surface'][m]['accuracy'] for x in syn)
        ch=mean(x['surface'][m]['chamfer_l1'] for x in syn)
        ku=mean(x['agreement'][m]['unverifiable'] for x in kit)
        bu=mean(x['agreement'][m]['unverifiable'] for x in blk)
        bt=mean(x['agreement'][m]['target_recovered'] for x in blk)
        bc=mean(x['agreement'][m]['contradicted'] for x in blk)
        print(f"{r:8s} {m[:22]:22s} GTrec {rec:.3f} inv2 {100*inv:.1f}% prec {100*pre:.1f}% acc {acc:.2f} chamfer {ch:.3f} | kitchen unverif {100*ku:.1f}% | blocks target-rec {100*bt:.1f}% unverif {100*bu:.1f}% contra {100*bc:.2f}%")
    print(r,'per-room GT rec (default):',' '.join('%.3f'%x['surface'][R]['recall_1'] for x in syn))
