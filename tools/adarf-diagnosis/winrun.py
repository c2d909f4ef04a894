import pickle, math, sys
import wfit
base,_=wfit.run(('uniform',0))
tr={(exp,e):wfit.data[exp][0][e] for exp in wfit.EXPS for e in wfit.data[exp][0]}
xh={(exp,e):tr[(exp,e)][0]+dx for exp,e,dx,dy in base}
for W in [float(a) for a in sys.argv[1:]]:
    res,summ=wfit.run(('win',W),xh)
    print('win',W,' '.join('%s: %.3f (dy %+.3f)'%(k[:6],sum(math.hypot(*v) for v in l)/len(l),sum(v[1] for v in l)/len(l)) for k,l in summ.items()),flush=True)
