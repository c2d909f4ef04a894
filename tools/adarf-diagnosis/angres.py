import pickle, math
allr=pickle.load(open('resid.pkl','rb'))
data=pickle.load(open('cells.pkl','rb'))
bins={}
for (exp,e),r in allr.items():
    tx,ty,_,_=data[exp][0][e]
    for xa,p in r.items():
        th=abs(math.degrees(math.atan2(xa-tx,ty)))
        b=int(th//10)
        bins.setdefault((exp[:6],b),[]).append(abs(p))
for exp in ['181219','190110','190115','190118']:
    print(exp,' '.join('%d-%d:%.2f(n%d)'%(b*10,b*10+10,sum(v)/len(v),len(v)) for b in range(7) for v in [bins.get((exp,b),[0])] ))
