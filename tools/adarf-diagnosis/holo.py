import pickle, math, cmath, sys
C=299792458.0
data=pickle.load(open('cells.pkl','rb'))
def holo(cells, x, y, sign=1, extra=None, yoff=0.0):
    acc={}
    for (xa,f,ph,R,n,rssi) in cells:
        d=math.hypot(x-xa, y-yoff)
        p=ph - sign*4*math.pi*f*d/C
        if extra: p-=extra(xa,f,x,y,rssi)
        a=acc.setdefault(f,[0.0,0.0,0])
        a[0]+=math.cos(p); a[1]+=math.sin(p); a[2]+=1
    return sum(math.hypot(a[0],a[1]) for a in acc.values())/sum(a[2] for a in acc.values())
def fit(cells, sign=1, extra=None, yoff=0.0, x0=(0.0,1.1), y0=(0.25,1.3), step=0.01):
    best=(-1,0,0)
    nx=int(round((x0[1]-x0[0])/step)); ny=int(round((y0[1]-y0[0])/step))
    for i in range(nx+1):
        x=x0[0]+i*step
        for j in range(ny+1):
            y=y0[0]+j*step
            h=holo(cells,x,y,sign,extra,yoff)
            if h>best[0]: best=(h,x,y)
    # refine
    h,x,y=best; s=step
    while s>0.0005:
        s/=2
        improved=True
        while improved:
            improved=False
            for dx,dy in ((s,0),(-s,0),(0,s),(0,-s)):
                hh=holo(cells,x+dx,y+dy,sign,extra,yoff)
                if hh>h: h,x,y=hh,x+dx,y+dy; improved=True
    return h,x,y
if __name__=='__main__':
    res={}
    for exp,(truth,out,xN) in data.items():
        for e,(tx,ty,line,zo) in truth.items():
            c=out[e]
            hp=fit(c,1,step=0.02); hm=fit(c,-1,step=0.02)
            ht=holo(c,tx,ty,1)
            res[(exp,e)]=(hp,hm,ht)
            print(exp[:6],e[-2:],line,'truth %.2f %.3f'%(tx,ty),'+: H=%.3f x=%.3f y=%.3f dx=%+.3f dy=%+.3f'%(hp[0],hp[1],hp[2],hp[1]-tx,hp[2]-ty),' -: H=%.3f'%hm[0],' Htruth=%.3f'%ht, flush=True)
    pickle.dump(res,open('holo.pkl','wb'))
