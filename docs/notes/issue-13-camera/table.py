import json, sys
import numpy as np
from rlpomcp.planner.approx_eval import PairedEpisode, summarise, paired_summary
rows = []
for f in sys.argv[1:]:
    rows += [json.loads(l) for l in open(f) if l.strip()]
pairs = [PairedEpisode(**r) for r in rows]
t = summarise(pairs)
print("| group | n | mean diff (approx - exact) | rel. | 95 % t-CI | 95 % bootstrap CI | Wilcoxon p | sd(diff) | sd(exact' - exact) | exact' - exact: mean, 95 % t-CI | exact / approx s per episode |")
print("|---|---|---|---|---|---|---|---|---|---|---|")
order = [k for k in t if "/" in k] + [k for k in t if "/" not in k]
for k in order:
    r = t[k]
    g = [p for p in pairs if (p.objective == k) or (f"{p.scenario}/{p.objective}" == k)]
    d = np.array([p.exact_reseeded_reward - p.exact_reward for p in g if p.exact_reseeded_reward is not None])
    ys = paired_summary(d, np.array([p.exact_reward for p in g]))
    print(f"| {k} | {r['n']} | {r['mean_diff']:+.2f} | {100*r['rel_mean_diff']:+.1f} % | [{r['t_ci95'][0]:+.2f}, {r['t_ci95'][1]:+.2f}] | [{r['bootstrap_ci95'][0]:+.2f}, {r['bootstrap_ci95'][1]:+.2f}] | {r['wilcoxon_p']:.3f} | {r['sd_binned_minus_exact']:.2f} | {r.get('sd_exact_reseeded_minus_exact', float('nan')):.2f} | {ys['mean_diff']:+.2f} [{ys['t_ci95'][0]:+.2f}, {ys['t_ci95'][1]:+.2f}] | {r['exact_s_mean']:.1f} / {r['binned_s_mean']:.2f} |")
print()
print("| scenario | objective | seed | exact | approx | exact' | approx lower? |")
print("|---|---|---|---|---|---|---|")
for p in sorted(pairs, key=lambda p: (p.scenario, p.objective, p.seed)):
    print(f"| {p.scenario.split(':')[1]} | {p.objective} | {p.seed} | {p.exact_reward:.1f} | {p.binned_reward:.1f} | {p.exact_reseeded_reward:.1f} | {'yes' if p.binned_reward < p.exact_reward else 'no'} |")
