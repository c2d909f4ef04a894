import pickle, math, sys, cmath
import wfit
allr=pickle.load(open('resid.pkl','rb'))
data=wfit.data
D2,D4='190110-09-50-8','190115-25-50-8'
def corrected(exp,e,src):
    r=allr[(src,e)]
    out=[]
    for (xa,f,ph,R,n,rssi) in data[exp][1][e]:
        k=round(xa,2)
        if k not in r: continue
        out.append((xa,f,ph-r[k],1.0))
    return out
for tgt,src in ((D4,D2),(D2,D4)):
    errs=[];base=[]
    for e,(tx,ty,_,_) in data[tgt][0].items():
        if (src,e) not in allr: continue
        h,x,y=wfit.fit(corrected(tgt,e,src))
        errs.append(math.hypot(x-tx,y-ty))
        print(tgt[:6],'corrected with',src[:6],'residual of tag',e[-2:],'dx %+.3f dy %+.3f'%(x-tx,y-ty),flush=True)
    print('mean 2D',sum(errs)/len(errs))
