import pickle, math, csv
from holo import holo, data
EXPS=list(data)
def ang2(a):
    return lambda xa,f,x,y,rssi: a*math.atan2(xa-x,y)**2
rm={}
for e in EXPS:
    for k,c in data[e][1].items(): rm[k+e]=sum(r[5] for r in c)/len(c)
def rs(b,key):
    m=rm[key]; return lambda xa,f,x,y,rssi: b*(rssi-m)
for name,mk,vals in (('theta^2',lambda a,key: ang2(a),[-3,-2,-1,-0.5,0,0.5,1,2,3]),('rssi',rs,[-0.2,-0.1,-0.05,0,0.05,0.1,0.2])):
    print(name)
    for v in vals:
        row=[]
        for e in EXPS:
            truth,out,_=data[e]
            row.append(sum(holo(out[k],tx,ty,1,extra=mk(v,k+e)) for k,(tx,ty,_,_) in truth.items())/len(truth))
        print('  %+5.2f '%v+' '.join('%.3f'%h for h in row))
