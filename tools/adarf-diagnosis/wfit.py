import pickle, math, sys
from multiprocessing import Pool
C=299792458.0
data=pickle.load(open('cells.pkl','rb'))
EXPS=list(data)
def holo(cells,x,y):
    acc={}
    for (xa,f,ph,w) in cells:
        p=ph-4*math.pi*f*math.hypot(x-xa,y)/C
        a=acc.setdefault(f,[0.0,0.0,0.0])
        a[0]+=w*math.cos(p); a[1]+=w*math.sin(p); a[2]+=w
    return sum(math.hypot(a[0],a[1]) for a in acc.values())/sum(a[2] for a in acc.values())
def fit(cells,x0=(-0.1,1.1),y0=(0.2,1.6),step=0.02):
    best=(-1,0,0)
    nx=int(round((x0[1]-x0[0])/step)); ny=int(round((y0[1]-y0[0])/step))
    for i in range(nx+1):
        x=x0[0]+i*step
        for j in range(ny+1):
            y=y0[0]+j*step
            h=holo(cells,x,y)
            if h>best[0]: best=(h,x,y)
    h,x,y=best; s=step
    while s>0.001:
        s/=2; imp=True
        while imp:
            imp=False
            for dx,dy in ((s,0),(-s,0),(0,s),(0,-s)):
                if not (x0[0]-0.2<=x+dx<=x0[1]+0.2 and y0[0]-0.2<=y+dy<=y0[1]+0.2): continue
                hh=holo(cells,x+dx,y+dy)
                if hh>h: h,x,y=hh,x+dx,y+dy; imp=True
    return h,x,y
def prep(cells,scheme,xhat=None):
    kind,par=scheme
    out=[]
    for (xa,f,ph,R,n,rssi) in cells:
        if kind=='uniform': w=1.0
        elif kind=='amp': w=10**(par*rssi/20)
        elif kind=='R': w=R**par   # per-cell phase stability
        elif kind=='win':
            if abs(xa-xhat)>par: continue
            w=1.0
        out.append((xa,f,ph,w))
    return out
def job(args):
    exp,e,scheme,xhat=args
    truth,out,_=data[exp]
    tx,ty,_,_=truth[e]
    h,x,y=fit(prep(out[e],scheme,xhat))
    return exp,e,x-tx,y-ty
def run(scheme,xhats=None):
    jobs=[(exp,e,scheme,(xhats or {}).get((exp,e))) for exp in EXPS for e in data[exp][0]]
    with Pool(2) as p: res=p.map(job,jobs)
    summ={}
    for exp,e,dx,dy in res: summ.setdefault(exp,[]).append((dx,dy))
    return res,summ
if __name__=='__main__':
    schemes=[eval(a) for a in sys.argv[1:]]
    allres={}
    for sc in schemes:
        res,summ=run(sc)
        allres[sc]=res
        print(sc,' '.join('%s: %.3f (dy %+.3f)'%(k[:6],sum(math.hypot(*v) for v in l)/len(l),sum(v[1] for v in l)/len(l)) for k,l in summ.items()),flush=True)
    pickle.dump(allres,open('w_%d.pkl'%abs(hash(tuple(schemes))),'wb'))
