"""Diagnosis: which part of the binned approximation moves srtm's root action values?

For a few root beliefs (exact belief after k moves of an episode), 40 random depth-10 paths per legal
first move (common to every variant) are valued with gamma=0.9 under variants that swap one component:
real belief (exact | binned at cell/3), fantasy (pixels rank 25 | centroid rank 1 | eigen rank r |
sub-cells rank 9), scoring (25 pixels | 3x3 quadrature). Mean observations (the default).
"""
import sys, itertools, json
import numpy as np
from scipy.linalg import solve_triangular
from scipy.stats import spearmanr
from threadpoolctl import threadpool_limits
from rlpomcp.scenarios import make_world
from rlpomcp.ipp import Episode, EpisodeConfig
from rlpomcp.planner.rows import EdgeTable, SummaryTable
from rlpomcp.belief.summary import BinnedBelief
from rlpomcp.planner.pomcp import POMCPPlanner, POMCPConfig
from rlpomcp.planner.policies import NAIVE_PARAMS
from rlpomcp.objectives import OBJECTIVES

scenario = sys.argv[1]; seeds = [int(s) for s in sys.argv[2].split(",")]; stops = [int(s) for s in sys.argv[3].split(",")]
NP, D, G = int(sys.argv[4]) if len(sys.argv) > 4 else 40, 10, 0.9
#: argv[5]: "all" (the first run) or "short" (the second run, at longer lengthscales; it was diag2.py).
VARIANT_SETS = {
    "all": [("exact","pixel","pixel"),("binned","centroid","quad"),("exact","centroid","pixel"),
            ("binned","pixel","pixel"),("exact","pixel","quad"),("exact","centroid","quad"),
            ("binned","eig3","quad"),("binned","eig3","pixel"),("binned","eig6","quad"),("binned","sub9","quad"),
            ("binned","pixel","quad"),("exact","eig3","pixel"),("exact","self","pixel"),("exact","nb4","pixel"),("exact","nb8","pixel"),("exact","eig6","pixel"),("exact","eig10","pixel")],
    "short": [("exact","pixel","pixel"),("binned","centroid","quad"),("exact","self","pixel"),("exact","nb4","pixel"),("exact","centroid","pixel")],
}
SET = sys.argv[5] if len(sys.argv) > 5 else "all"
out = []
with threadpool_limits(1):
  for seed in seeds:
    world = make_world(scenario, seed, "test")
    exact = EdgeTable.build(world)
    lat = world.lattice
    origin = np.asarray(lat.origin, float); cell = np.broadcast_to(np.asarray(lat.spacing, float), origin.shape)
    summ = SummaryTable.build(exact, origin, cell, 3)
    Upx = len(exact.loc_xyz)
    atoms = np.vstack([exact.loc_xyz, summ.table.loc_xyz])  # pixel locs, then summary locs
    A = lat.n_moves
    for obj in ("entropy", "ei", "pi"):
      ep = Episode(world, EpisodeConfig(steps=50, objective=obj), seed)
      planner = POMCPPlanner(POMCPConfig(belief="binned"))
      done = 0
      for stop in stops:
        while done < stop:
            d = planner.plan(ep, NAIVE_PARAMS)
            ep.execute(d.moves[:1]); done += 1
        bel = ep.belief; kern = bel.kernel
        snoise = summ.noise(kern)
        fn = OBJECTIVES.get(obj); zs = ep.objective.zscore
        best0 = bel.best_mean() if obj != "entropy" else 0.0
        binned = BinnedBelief.from_belief(bel, origin, cell / 3)
        # eigen basis of one footprint's prior covariance (translation invariant)
        e0 = np.flatnonzero(exact.edge_loc[:, 0] >= 0)[0]
        P0 = exact.loc_xyz[exact.edge_loc[e0]]
        w_, Q = np.linalg.eigh(kern(P0, P0)); Q = Q[:, ::-1]; w_ = w_[::-1]
        rng = np.random.default_rng(100 + seed * 7 + stop)
        root = ep.pose
        legal0 = lat.legal_moves(root)
        paths = []
        for a0 in legal0:
            for _ in range(NP):
                p = lat.step(root, a0); es = [root * A + a0]
                for t in range(1, D):
                    lm = lat.legal_moves(p); a = int(lm[rng.integers(len(lm))]); es.append(p * A + a); p = lat.step(p, a)
                paths.append((a0, es))
        reals = {"exact": bel, "binned": binned}
        Vall = {}
        for rn, rb in reals.items():
            V = solve_triangular(rb.L, kern(rb.X, atoms), lower=True)
            Vall[rn] = (V, rb.prior_mean + V.T @ rb.beta)
        variants = VARIANT_SETS[SET]
        rets = {v: [] for v in variants}
        for a0, es in paths:
            # atom indices per edge
            pix = [exact.edge_loc[e] for e in es]
            cen = [Upx + summ.table.edge_loc[e, :1] for e in es]
            sub = [Upx + summ.edge_px[e] for e in es]
            idx = np.unique(np.concatenate(pix + cen + sub))
            pos = {int(u): i for i, u in enumerate(idx)}
            Z = atoms[idx]; Kzz = kern(Z, Z)
            for rn in reals:
                V, mu_all = Vall[rn]
                Vz = V[:, idx]; S0 = Kzz - Vz.T @ Vz; mu = mu_all[idx]
                for v in variants:
                    if v[0] != rn: continue
                    _, fan, sc = v
                    S = S0.copy(); best = best0; g = 0.0
                    if fan in ("self", "nb4", "nb8"):
                        cxy = [summ.table.loc_xyz[cen[t][0] - Upx] for t in range(len(es))]
                        lim = 1.01 * float(cell[0])
                        def near(a, b):
                            d = np.abs(cxy[a] - cxy[b])
                            if fan == "self": return bool(np.all(d < 1e-6))
                            if fan == "nb8": return bool(np.all(d < lim))
                            return bool(d.sum() < lim)
                        for t, e in enumerate(es):
                            si = np.array([pos[int(u)] for u in pix[t]])
                            prev = [pos[int(u)] for t2 in range(t) if near(t, t2) for u in pix[t2]]
                            Sb = S0[np.ix_(si, si)]
                            if prev:
                                pv = np.array(prev); Spp = S0[np.ix_(pv, pv)] + kern.noise_var * np.eye(len(pv)); Sbp = S0[np.ix_(si, pv)]
                                var = np.diag(Sb) - np.sum(Sbp * np.linalg.solve(Spp, Sbp.T).T, 1)
                            else:
                                var = np.diag(Sb)
                            r = float(np.sum(fn(mu[si], var, best, zs)))
                            if obj != "entropy": best = max(best, float(mu[si].max()))
                            g += G ** t * r
                        rets[v].append(g); continue
                    for t, e in enumerate(es):
                        if sc == "pixel":
                            si = np.array([pos[int(u)] for u in pix[t]]); w = np.ones(len(si))
                        else:
                            si = np.array([pos[int(u)] for u in sub[t]]); w = summ.weight[sub[t] - Upx]
                        var = np.diag(S)[si]
                        r = float(np.sum(w * fn(mu[si], var, best, zs)))
                        if obj != "entropy": best = max(best, float(mu[si].max()))
                        g += G ** t * r
                        # fantasy functionals
                        if fan == "pixel":
                            fi = np.array([pos[int(u)] for u in pix[t]]); Gm = np.zeros((len(fi), len(idx))); Gm[np.arange(len(fi)), fi] = 1; R = np.full(len(fi), kern.noise_var)
                        elif fan == "centroid":
                            fi = np.array([pos[int(cen[t][0])]]); Gm = np.zeros((1, len(idx))); Gm[0, fi] = 1; R = snoise[cen[t] - Upx]
                        elif fan == "sub9":
                            fi = np.array([pos[int(u)] for u in sub[t]]); Gm = np.zeros((len(fi), len(idx))); Gm[np.arange(len(fi)), fi] = 1; R = snoise[sub[t] - Upx]
                        else:
                            rr = int(fan[3:]); fi = np.array([pos[int(u)] for u in pix[t]]); Gm = np.zeros((rr, len(idx))); Gm[:, fi] = Q[:, :rr].T; R = np.full(rr, kern.noise_var)
                        SG = S @ Gm.T; M = Gm @ SG + np.diag(R)
                        S = S - SG @ np.linalg.solve(M, SG.T)
                    rets[v].append(g)
        acts = np.array([a for a, _ in paths])
        Qs = {v: np.array([np.mean(np.array(rets[v])[acts == a]) for a in legal0]) for v in variants}
        qe = Qs[variants[0]]
        row = {"seed": seed, "obj": obj, "stop": stop, "n": bel.n, "ls": float(kern.scales(2)[0]), "legal": [int(a) for a in legal0], "eig": [float(x) for x in w_[:8]], "noise": kern.noise_var}
        for v in variants:
            q = Qs[v]; ch = int(np.argmax(q))
            row["/".join(v)] = {"regret": float(qe.max() - qe[ch]), "rel_regret": float((qe.max() - qe[ch]) / (np.ptp(qe) + 1e-12)),
                                "same": bool(ch == int(np.argmax(qe))), "rho": float(spearmanr(q, qe)[0]) if len(q) > 2 else float("nan"),
                                "path_corr": float(np.corrcoef(rets[v], rets[variants[0]])[0, 1]), "Q": [round(float(x), 4) for x in q]}
        out.append(row)
        print(json.dumps({k: (row[k] if not isinstance(row[k], dict) else {kk: row[k][kk] for kk in ("rel_regret", "same", "path_corr")}) for k in row if k not in ("eig",)}), flush=True)
json.dump(out, open(f"/tmp/i13/diag{'' if SET == 'all' else '2'}_{scenario.split(':')[1]}.json", "w"))
