import pickle, math, csv
from holo import holo, data
EXPS=list(data)
# per-tag current estimates (python hologram == tagtwin within mm), use tagtwin's tags.csv
est={}
for e in EXPS:
    t={r['epc']:r for r in csv.DictReader(open(f'{e}/truth.csv'))}
    g={r['epc']:r for r in csv.DictReader(open(f'{e}/tags.csv'))}
    est[e]={k:(float(g[k]['x'])-float(t[k]['x']),float(g[k]['y'])-float(t[k]['y'])) for k in t}
deltas=[i*0.01 for i in range(-30,31)]
Ht={}
for e in EXPS:
    truth,out,_=data[e]
    for d in deltas:
        Ht[(e,d)]=sum(holo(out[k],tx,ty,1,yoff=d) for k,(tx,ty,_,_) in truth.items())/len(truth)
for e in EXPS:
    print(e[:6],'best delta by truth coherence on this exp alone: %+.2f'%max(deltas,key=lambda d:Ht[(e,d)]))
for held in EXPS:
    tr=[e for e in EXPS if e!=held]
    d=max(deltas,key=lambda d:sum(Ht[(e,d)] for e in tr))
    errs=[math.hypot(dx,dy+d) for dx,dy in est[held].values()]
    base=[math.hypot(dx,dy) for dx,dy in est[held].values()]
    print('held %s: delta(fit on other 3)=%+.2f  mean2D %.3f -> %.3f'%(held[:6],d,sum(base)/len(base),sum(errs)/len(errs)))
