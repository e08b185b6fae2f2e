"""Root-decision agreement: at roots along episodes, the first committed move of each planning belief vs
the exact planner's (same episode RNG state), and of the exact planner with another RNG state."""
import sys, copy, json, time
import numpy as np
from threadpoolctl import threadpool_limits
from rlpomcp.scenarios import make_world
from rlpomcp.ipp import Episode, EpisodeConfig
from rlpomcp.planner.pomcp import POMCPPlanner, POMCPConfig
from rlpomcp.planner.policies import NAIVE_PARAMS
scenario = sys.argv[1]; seeds = [int(x) for x in sys.argv[2].split(",")]; stops = [int(x) for x in sys.argv[3].split(",")]
res = []
with threadpool_limits(1):
  for seed in seeds:
    w = make_world(scenario, seed, "test")
    for obj in ("entropy", "ei", "pi"):
        ep = Episode(w, EpisodeConfig(steps=50, objective=obj), seed)
        drive = POMCPPlanner(POMCPConfig(belief="auto")); done = 0
        planners = {m: POMCPPlanner(POMCPConfig(belief=m)) for m in ("exact", "auto", "binned")}
        for stop in stops:
            while done < stop:
                d = drive.plan(ep, NAIVE_PARAMS); ep.execute(d.moves[:1]); done += 1
            state = ep.rng.bit_generator.state
            first = {}
            for m, pl in planners.items():
                ep.rng.bit_generator.state = state
                t0 = time.thread_time(); d = pl.plan(ep, NAIVE_PARAMS); dt = time.thread_time() - t0
                first[m] = (int(d.moves[0]), pl.last.belief, round(dt, 3), len(d.moves))
            ep.rng.bit_generator.state = state; ep.rng.random(7)
            d = planners["exact"].plan(ep, NAIVE_PARAMS); first["exact2"] = (int(d.moves[0]), "exact", 0, len(d.moves))
            ep.rng.bit_generator.state = state
            row = dict(seed=seed, obj=obj, stop=stop, first=first)
            res.append(row); print(json.dumps(row), flush=True)
json.dump(res, open(f"/tmp/i13/agree_{scenario.split(':')[1]}.json", "w"))
for obj in ("entropy", "ei", "pi"):
    rr = [r for r in res if r["obj"] == obj]
    print(obj, len(rr), {m: sum(r["first"][m][0] == r["first"]["exact"][0] for r in rr) for m in ("auto", "binned", "exact2")})
