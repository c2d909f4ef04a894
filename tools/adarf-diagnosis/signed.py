import csv,sys
EXPS=['181219-05-50-8','190110-09-50-8','190115-25-50-8','190118-03-50-8']
for e in EXPS:
    t={r['epc']:r for r in csv.DictReader(open(f'{e}/truth.csv'))}
    g={r['epc']:r for r in csv.DictReader(open(f'{e}/tags.csv'))}
    dxs=[];dys=[]
    for k in t:
        tx,ty=float(t[k]['x']),float(t[k]['y'])
        x,y=float(g[k]['x']),float(g[k]['y'])
        dxs.append(x-tx);dys.append(y-ty)
        print(e[:6],k[-2:],'tx=%.2f ty=%.3f dx=%+.3f dy=%+.3f e=%.3f'%(tx,ty,x-tx,y-ty,((x-tx)**2+(y-ty)**2)**.5), g[k]['note'][:60])
    n=len(dxs); print('  mean dx %+.3f mean dy %+.3f  median dy %+.3f'%(sum(dxs)/n,sum(dys)/n,sorted(dys)[n//2]))
