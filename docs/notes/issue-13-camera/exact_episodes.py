"""Run the exact episodes of seeds lo..hi-1 (and the reseeded yardstick) into the cache."""
import sys
from pathlib import Path
from threadpoolctl import threadpool_limits
from rlpomcp.planner.approx_eval import ExactCache, RESEED
lo, hi = int(sys.argv[1]), int(sys.argv[2])
cache = ExactCache(Path(sys.argv[3]))
with threadpool_limits(1):
    for sc in sys.argv[4:]:
        for seed in range(lo, hi):
            for obj in __import__("os").environ.get("OBJS", "entropy,ei,pi").split(","):
                for es in (seed, seed + RESEED):
                    r = cache.get(sc, obj, seed, es, 50)
                    print(sc, obj, seed, es, round(r.reward, 3), r.seconds, flush=True)
