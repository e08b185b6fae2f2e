import numpy as np
from rlpomcp.scenarios import make_world
from rlpomcp.ipp import Episode, EpisodeConfig
from rlpomcp.planner.pomcp import POMCPPlanner, POMCPConfig
from rlpomcp.planner.policies import NAIVE_PARAMS
from rlpomcp.planner.local import reachable_cells
seed=2
w = make_world("bay-camera:srtm", seed, "test")
ep = Episode(w, EpisodeConfig(steps=50, objective="ei"), seed)
pl = POMCPPlanner(POMCPConfig(belief="auto"))
for t in range(25):
    d = pl.plan(ep, NAIVE_PARAMS); ep.execute(d.moves[:1])
print(pl.last.belief, ep.belief.n, ep.belief.kernel)
lb = pl._local; tab = pl._table
cells = reachable_cells(tab.transitions, lb.cells.edge_cell, ep.pose, 10)
lb.update(ep.belief, tab, np.ones(len(tab.loc_xyz)), cells)
errs=[];verr=[];v1=[]
b = ep.belief; kern=b.kernel
for c in cells:
    P = tab.loc_xyz[lb.cells.cell_px[c]]
    mu, var = b.predict(P)
    errs.append(np.max(np.abs(mu - lb.cell_mu[c]))); verr.append(np.max(np.abs(var - lb.cell_var[c,0])))
    # one fantasy of the cell (exact): full cov
    from scipy.linalg import solve_triangular
    V = solve_triangular(b.L, kern(b.X, P), lower=True); S = kern(P,P) - V.T@V
    S1 = S - S @ np.linalg.solve(S + kern.noise_var*np.eye(25), S)
    v1.append(np.max(np.abs(np.diag(S1) - lb.cell_var[c,1])))
print("cells", len(cells), "max mu err", max(errs), "max var err", max(verr), "max var1 err", max(v1), "s2", kern.signal_var)
import rlpomcp.planner.local as L
import time
for R in ():
    L.LOCAL_RADIUS = R
    lb.sig.fill(-1); t0=time.thread_time(); lb.update(ep.belief, tab, np.ones(len(tab.loc_xyz)), cells); dt=time.thread_time()-t0
    e=[np.abs(b.predict(tab.loc_xyz[lb.cells.cell_px[c]])[1] - lb.cell_var[c,0])/b.predict(tab.loc_xyz[lb.cells.cell_px[c]])[1] for c in cells]
    e=np.concatenate(e); print(R, "mu err max", e.max(), "p99", np.quantile(e,0.99), "median", np.median(e), "time", dt)
