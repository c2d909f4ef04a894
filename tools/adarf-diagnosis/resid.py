import pickle, math, cmath
C=299792458.0
data=pickle.load(open('cells.pkl','rb'))
def resid(cells,x,y):
    # per channel offset removed; returns dict xa->mean residual over channels (wrapped)
    byf={}
    for (xa,f,ph,R,n,rssi) in cells:
        p=ph-4*math.pi*f*math.hypot(x-xa,y)/C
        byf.setdefault(f,[]).append((xa,p))
    out={}
    for f,l in byf.items():
        m=cmath.phase(sum(cmath.exp(1j*p) for _,p in l))
        for xa,p in l:
            out.setdefault(round(xa,2),[]).append(cmath.exp(1j*(p-m)))
    return {k:cmath.phase(sum(v)) for k,v in sorted(out.items())}
allr={}
for exp,(truth,out,xN) in data.items():
    print(exp)
    xs=sorted(round(v,2) for v in xN.values())
    print('   xa: '+' '.join('%5.2f'%x for x in xs[::3]))
    for e,(tx,ty,line,zo) in truth.items():
        r=resid(out[e],tx,ty)
        allr[(exp,e)]=r
        print('  %s %.2f '%(e[-2:],tx)+' '.join('%+5.1f'%r.get(x,float('nan')) for x in xs[::3]))
pickle.dump(allr,open('resid.pkl','wb'))
