"""A sweep across a Ray cluster: one task per seed, each a whole run through the skibot wheel.

    python3 examples/ray_sweep.py --seeds 200 --first 1000 --out runs/ray [--address auto]
        [--set KEY=VALUE ...] [--compare SWEEP_DIR]

Each task runs `skibot.run(overrides=..., seed=s)` on whichever node Ray gives it and returns
the run's summary; the driver writes `OUT/runs.jsonl` in the layout of `skibot sweep`'s journal
(one line per seed, `{"seed": s, "summary": {...}}`, by seed) and prints the success rate. The
same scenario and seed give the same run on any machine, so the results are those of a
one-machine sweep: `--compare DIR` checks every summary against the journal of
`skibot sweep --seeds N --first F --set ... --out DIR` and exits 1 on any difference.

`--address auto` joins a running cluster (`ray start --head` on one node, `ray start
--address HEAD:6379` on the others, the wheel installed on each); without it a local Ray
instance is started with the machine's cores. `--set` takes `skibot sweep`'s KEY=VALUE (the
value in TOML syntax). Needs `pip install ray` and the skibot wheel (README, From Python).
"""

import argparse
import json
import os
import sys
import tomllib

import ray

import skibot


def overrides(sets):
    """`KEY=VALUE` pairs (VALUE in TOML) as {dotted key: Python value}."""
    out = {}
    for s in sets:
        key, sep, value = s.partition("=")
        if not sep:
            raise SystemExit(f"--set {s}: expected KEY=VALUE")
        out[key] = tomllib.loads(f"v = {value}")["v"]
    return out


@ray.remote
def one_run(seed, sets):
    """One run of the default scenario with `sets`, its summary (or the error naming a field)."""
    try:
        return {"seed": seed, "summary": skibot.run(overrides=sets, seed=seed)}
    except ValueError as e:
        return {"seed": seed, "error": str(e)}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=16)
    ap.add_argument("--first", type=int, default=1000)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--address", help="a running Ray cluster (`auto`); default: a local instance")
    ap.add_argument("--out", default="runs/ray")
    ap.add_argument("--compare", metavar="SWEEP_DIR", help="a `skibot sweep` of the same seeds")
    a = ap.parse_args()
    sets = overrides(a.set)
    if a.address:
        ray.init(address=a.address, log_to_driver=False)
    else:
        ray.init(include_dashboard=False, log_to_driver=False)
    try:
        seeds = range(a.first, a.first + a.seeds)
        rows = sorted(ray.get([one_run.remote(s, sets) for s in seeds]), key=lambda r: r["seed"])
    finally:
        ray.shutdown()
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "runs.jsonl"), "w") as f:
        for r in rows:
            f.write(json.dumps(r) + "\n")
    ok = [r for r in rows if "summary" in r and r["summary"]["outcome"] == "finished"
          and r["summary"]["gates_passed"] == r["summary"]["gates_total"]]
    print(json.dumps({"runs": len(rows), "success_rate": len(ok) / max(len(rows), 1),
                      "out": a.out}))
    if a.compare:
        with open(os.path.join(a.compare, "runs.jsonl")) as f:
            theirs = {r["seed"]: r for r in map(json.loads, f)}
        differ = [r["seed"] for r in rows
                  if theirs.get(r["seed"], {}).get("summary") != r.get("summary")]
        if differ or len(theirs) != len(rows):
            print(f"differ from {a.compare}: seeds {differ}, {len(theirs)} runs there", file=sys.stderr)
            sys.exit(1)
        print(f"identical to {a.compare}: {len(rows)} runs")


if __name__ == "__main__":
    main()
