import gzip, math, cmath, os, json, sys
ROOT=os.path.join(os.environ.get('TAGTWIN_SHARED_DATA', '/work/shared/data'), 'adarf')
EXPS=['181219-05-50-8','190110-09-50-8','190115-25-50-8','190118-03-50-8']
C=299792458.0
def load(exp):
    d=os.path.join(ROOT,exp)
    truth={}
    for i,l in enumerate(open(os.path.join(d,'ground_truth.csv'))):
        if i==0: continue
        p=l.strip().split(',')
        truth[p[0]]=(float(p[1]),float(p[2]),int(p[4]),float(p[5]))
    cells={}  # (epc,N,f)->[sum cos, sum sin, n, sum rssi]
    xs={}
    for N in range(50):
        with gzip.open(os.path.join(d,f'{N}.csv.gz'),'rt',encoding='utf-8-sig') as fh:
            hdr=fh.readline().strip().split(',')
            ie,if_,ir,ip,ix=[hdr.index(k) for k in ('epc','frequency','RSSI','phase','x')]
            for l in fh:
                p=l.split(',')
                e=p[ie]
                if e not in truth: continue
                f=float(p[if_]); ph=float(p[ip]); x=float(p[ix])
                xs.setdefault(N,set()).add(x)
                k=(e,N,f)
                c=cells.get(k)
                if c is None: c=cells[k]=[0,0,0,0]
                c[0]+=math.cos(ph); c[1]+=math.sin(ph); c[2]+=1; c[3]+=float(p[ir])
    xN={N:sum(v)/len(v) for N,v in xs.items()}
    assert all(len(v)==1 for v in xs.values())
    out={}
    for (e,N,f),c in cells.items():
        R=math.hypot(c[0],c[1])/c[2]
        out.setdefault(e,[]).append((xN[N],f,math.atan2(c[1],c[0]),R,c[2],c[3]/c[2]))
    return truth,out,xN
if __name__=='__main__':
    import pickle
    data={}
    for e in EXPS:
        t,o,x=load(e); data[e]=(t,o,x)
        print(e,len(t),{k:len(v) for k,v in o.items()}, min(x.values()),max(x.values()))
    pickle.dump(data,open('cells.pkl','wb'))
