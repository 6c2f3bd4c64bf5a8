"""Would a sentence reference that runs in time, from the leading rest's mean to the trailing rest's, take out
motion no model can predict? Per mode, over the speech frames of the validation and test sentences: the mean
square of y (the still face's error against the fixed reference) and of y minus that ramp.
Usage: python tests/grid/ramp_reference.py CORPUS"""
import sys

sys.path.insert(0, ".")
import numpy as np  # noqa: E402

from synthesis.corpus import Corpus, rest_frames  # noqa: E402
from synthesis.corpus.format import speech_span  # noqa: E402

c=Corpus(sys.argv[1])
E0=[];E1=[];E2=[];V=[]
for u in c.ids('test')+c.ids('val'):
    y=c.visual(u); n=len(y); ph=c.phones(u)
    rest=rest_frames(ph,n,c.fps); t=np.arange(n)/c.fps; s,e=speech_span(ph)
    lead=rest&(t<s); trail=rest&(t>=e)
    sp=(t>=s)&(t<e)
    if not lead.any() or not trail.any() or sp.sum()<5: continue
    a,b=y[lead].mean(0),y[trail].mean(0)
    ta,tb=t[lead].mean(),t[trail].mean()
    w=np.clip((t-ta)/(tb-ta),0,1)[:,None]
    ramp=a+(b-a)*w
    ys=y[sp]
    E0.append((ys**2).sum(0)); E1.append(((ys-ramp[sp])**2).sum(0)); V.append(((ys-ys.mean(0))**2).sum(0)); E2.append(sp.sum())
E0=np.sum(E0,0);E1=np.sum(E1,0);V=np.sum(V,0)
print("modes   still-face error   ramp error   ratio   within-speech var")
for k in list(range(8))+[10,20,30,40,46]:
    print(f"{k+1:3d} {E0[k]/sum(E2):12.1f} {E1[k]/sum(E2):12.1f} {E1[k]/E0[k]:7.2f} {V[k]/sum(E2):10.1f}")
print(f"all {E0.sum() / sum(E2):12.1f} {E1.sum() / sum(E2):12.1f} {E1.sum() / E0.sum():7.2f}")
print(f"modes 6-{len(E0)}: ramp error / still-face error {E1[5:].sum() / E0[5:].sum():.2f}")
