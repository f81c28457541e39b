#!/usr/bin/env python3
"""Tune navigation parameters with CMA-ES over generated courses, and report the improvement
on courses it never saw.

    python3 examples/tune_navigation.py [--generations 4] [--popsize 6] [--tune 12] [--held-out 40]

The objective of one setting is its mean over generated courses (`course.generator = {}`, the
course and the terrain follow the seed) of the run's time over the quickest line
(`time_vs_optimal`), a run that does not finish with every gate counting 2. CMA-ES (the `cma`
package) searches three of navigation's parameters, scaled to their defaults: the line's
clearance from the fences (`navigation.line_clearance_m`), the preview that leads the turns
(`navigation.preview_s`) and the lookahead of the line follower (`navigation.lookahead_s`).
Tuning uses seeds 500 on; the defaults and the tuned setting are then scored on seeds 1000 on,
held out. Needs the skibot wheel (README, From Python) and `pip install cma`.
"""
import argparse
import json
from concurrent.futures import ThreadPoolExecutor

import numpy as np

import skibot

PARAMS = {
    "navigation.line_clearance_m": 0.5,
    "navigation.preview_s": 0.6,
    "navigation.lookahead_s": 1.0,
}


def setting(x):
    """Scaled parameters (1 = the default) as overrides, kept within 0.3 to 3 times."""
    return {k: float(d * np.clip(v, 0.3, 3.0)) for (k, d), v in zip(PARAMS.items(), x)}


def score(overrides, seeds, pool):
    o = {"course.generator": {}, **overrides}

    def one(seed):
        try:
            s = skibot.run(overrides=o, seed=seed)
        except ValueError:
            return 2.0
        ok = s["outcome"] == "finished" and s["gates_passed"] == s["gates_total"]
        return s["time_vs_optimal"] if ok and s.get("time_vs_optimal") else 2.0

    values = list(pool.map(one, seeds))
    return float(np.mean(values)), sum(v < 2.0 for v in values)


def main():
    import cma

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--generations", type=int, default=4)
    ap.add_argument("--popsize", type=int, default=6)
    ap.add_argument("--tune", type=int, default=12, help="tuning courses (seeds 500 on)")
    ap.add_argument("--held-out", type=int, default=40, help="held-out courses (seeds 1000 on)")
    ap.add_argument("--json", help="write the result here")
    a = ap.parse_args()
    tune = list(range(500, 500 + a.tune))
    held = list(range(1000, 1000 + a.held_out))
    with ThreadPoolExecutor(2) as pool:
        es = cma.CMAEvolutionStrategy(
            [1.0] * len(PARAMS), 0.3, {"popsize": a.popsize, "seed": 7, "verbose": -9}
        )
        for g in range(a.generations):
            xs = es.ask()
            fs = [score(setting(x), tune, pool)[0] for x in xs]
            es.tell(xs, fs)
            print(f"generation {g + 1}: best on the tuning courses {min(fs):.4f}")
        best = setting(es.result.xbest)
        t_default = score({}, tune, pool)
        t_best = score(best, tune, pool)
        h_default = score({}, held, pool)
        h_best = score(best, held, pool)
    result = {
        "tuned": best,
        "tuning_seeds": [tune[0], tune[-1]],
        "held_out_seeds": [held[0], held[-1]],
        "tuning": {"default": t_default[0], "tuned": t_best[0]},
        "held_out": {
            "default": h_default[0], "tuned": h_best[0],
            "finished_default": h_default[1], "finished_tuned": h_best[1], "courses": len(held),
        },
    }
    print(json.dumps(result, indent=1))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
