#!/usr/bin/env python3
"""The robustness table of docs/robustness.md: `skibot sweep` over rows of conditions.

    python3 tools/robustness.py --seeds 50 --first 1000 --out runs/robustness [--md docs/robustness.md]
    python3 tools/robustness.py --random 600 --first 7000    # random conditions, one run each

Each row changes one thing from the default scenario (slope, gate spacing, bumps, start speed)
or generates the course from the seed. Seeds from 1000 on are held out: the controllers and
navigation were tuned on seeds 500-529 of the same rows. `--random N` instead skis N generated
courses, each under conditions drawn from its seed (`RANDOM` below), and checks the feasibility
test on them: of the courses it calls feasible, how many were finished. Needs only the Python standard library
and a built `skibot` (found on PATH, or target/release/skibot).
"""

import argparse
import csv
import json
import os
import subprocess
import sys

from skibot_exe import skibot


def gates(spacing, offset=1.5, n=4, first=15.0):
    """Alternating gates `spacing` apart, the default course's layout."""
    items = []
    for i in range(n):
        color = "blue" if i % 2 == 0 else "red"
        y = -offset if i % 2 == 0 else offset
        items.append('{x_m=%.3f,y_m=%.3f,color="%s"}' % (first + i * spacing, y, color))
    finish = first + (n - 1) * spacing + 15.0
    return ["course.gates=[" + ",".join(items) + "]", "course.finish_x_m=%.3f" % finish]


ROWS = [
    ("default (7 deg, 15 m, 0.5 cm bumps, 2 m/s)", []),
    ("slope 6 deg", ["terrain.slope_deg=6.0"]),
    ("slope 10 deg", ["terrain.slope_deg=10.0"]),
    ("slope 15 deg", ["terrain.slope_deg=15.0"]),
    ("gate spacing 12 m", gates(12.0)),
    ("gate spacing 20 m", gates(20.0)),
    ("bumps 2 cm RMS", ["terrain.bumps_rms_m=0.02"]),
    ("bumps 3 cm RMS", ["terrain.bumps_rms_m=0.03"]),
    ("start speed 0.5 m/s", ["course.start_speed_mps=0.5"]),
    ("start speed 4 m/s", ["course.start_speed_mps=4.0"]),
    ("generated courses", ["course.generator={}"]),
]


def row(exe, name, sets, seeds, first, out, generated_seeds):
    n = generated_seeds if "course.generator={}" in sets else seeds
    args = [exe, "sweep", "--seeds", str(n), "--first", str(first), "--out", out, "--quiet"]
    for s in sets:
        args += ["--set", s]
    subprocess.run(args, check=True, stdout=subprocess.DEVNULL)
    with open(os.path.join(out, "runs.csv")) as f:
        runs = list(csv.DictReader(f))
    with open(os.path.join(out, "sweep.json")) as f:
        summary = json.load(f)
    ok = [r for r in runs if r["outcome"] == "finished" and r["gates_passed"] == r["gates_total"]]
    feasible = [r for r in runs if r["course_feasible"] == "true"]
    feasible_ok = [r for r in feasible if r in ok]
    cop = [float(r["max_zmp_deviation_ratio"]) for r in runs if r["max_zmp_deviation_ratio"]]
    ratio = [float(r["time_vs_optimal"]) for r in ok if r.get("time_vs_optimal")]
    within = lambda bound: sum(1 for c in cop if c <= bound) / max(len(cop), 1)
    return {
        "row": name,
        "runs": len(runs),
        "success": len(ok) / max(len(runs), 1),
        "feasible": len(feasible),
        "feasible_success": (len(feasible_ok) / len(feasible)) if feasible else None,
        "cop_mean": sum(cop) / max(len(cop), 1),
        "cop_worst": max(cop) if cop else float("nan"),
        "cop_within_half": within(0.5),
        "cop_within_06": within(0.6),
        "time_vs_optimal_mean": (sum(ratio) / len(ratio)) if ratio else None,
        "time_vs_optimal_worst": max(ratio) if ratio else None,
        "fell": summary.get("fell", 0),
        "invalid": summary.get("invalid", 0),
    }


def markdown(rows, seeds, first, generated_seeds):
    def pct(v):
        # whole percents, with as many decimals as it takes not to round to all or none
        if v is None:
            return "-"
        p = 100 * v
        digits = 0
        while digits < 6 and 0 < p < 100 and round(p, digits) in (0, 100):
            digits += 1
        return "%.*f %%" % (digits, p)

    num = lambda v: "-" if v is None else "%.2f" % v
    lines = [
        "| condition | runs | finished, all gates | called feasible | feasible finished | true CoP max, mean / worst (b_sr) | runs within 0.5 / 0.6 b_sr | time / optimal, mean / worst | fell |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            "| %s | %d | %s | %d | %s | %.2f / %.2f | %s / %s | %s / %s | %d |"
            % (
                r["row"],
                r["runs"],
                pct(r["success"]),
                r["feasible"],
                pct(r["feasible_success"]),
                r["cop_mean"],
                r["cop_worst"],
                pct(r["cop_within_half"]),
                pct(r["cop_within_06"]),
                num(r["time_vs_optimal_mean"]),
                num(r["time_vs_optimal_worst"]),
                r["fell"],
            )
        )
    lines.append("")
    lines.append(
        "Seeds %d to %d (generated courses: %d seeds); made by `python3 tools/robustness.py --seeds %d --first %d --generated %d`."
        % (first, first + seeds - 1, generated_seeds, seeds, first, generated_seeds)
    )
    return "\n".join(lines) + "\n"


# Random conditions: each drawn uniformly from these ranges by the run's seed.
RANDOM = [
    ("terrain.slope_deg", 5.5, 9.5, 2),
    ("terrain.bumps_rms_m", 0.0, 0.02, 4),
    ("snow.friction", 0.06, 0.12, 3),
    ("course.start_speed_mps", 0.5, 4.0, 2),
    ("contact.lateral_friction", 0.4, 1.0, 2),
    ("mismatch.mass_scale", 0.95, 1.12, 3),
]


def random_conditions(seed):
    """The changes to the default scenario for the random run `seed`."""
    import random

    rng = random.Random(seed)
    return {k: round(rng.uniform(lo, hi), nd) for k, lo, hi, nd in RANDOM}


def random_runs(exe, n, first, out, extra):
    """`n` generated courses under random conditions, two at a time; prints what it found."""
    from concurrent.futures import ThreadPoolExecutor

    def one(seed):
        sets = random_conditions(seed)
        # a --set of a drawn key wins, and is what the report lists
        for kv in extra:
            k, _, v = kv.partition("=")
            if k in sets:
                sets[k] = v
        args = [exe, "run", "--no-log", "--quiet", "--seed", str(seed), "--out", os.path.join(out, str(seed))]
        others = [kv for kv in extra if kv.partition("=")[0] not in sets]
        for s in ["course.generator={}"] + ["%s=%s" % kv for kv in sets.items()] + others:
            args += ["--set", s]
        r = subprocess.run(args, capture_output=True, text=True)
        try:
            return seed, sets, json.loads(r.stdout)
        except ValueError:
            return seed, sets, {"error": r.stderr.strip()[-300:]}

    with ThreadPoolExecutor(2) as ex:
        res = list(ex.map(one, range(first, first + n)))
    ok = lambda s: s.get("outcome") == "finished" and s.get("gates_passed") == s.get("gates_total")
    feasible = [r for r in res if r[2].get("course_feasible")]
    missed = [r for r in feasible if not ok(r[2])]
    report = {
        "runs": len(res),
        "finished": sum(1 for r in res if ok(r[2])),
        "called_feasible": len(feasible),
        "feasible_finished": len(feasible) - len(missed),
        "errors": [r[0] for r in res if "error" in r[2]],
        "feasible_missed": [
            {"seed": s, "conditions": c, "outcome": r.get("outcome"), "gates_passed": r.get("gates_passed"),
             "gates_total": r.get("gates_total")}
            for s, c, r in missed
        ],
    }
    print(json.dumps(report, indent=1))
    return report


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--first", type=int, default=None,
                    help="first seed (1000 on: held out; the table's default 1000, --random's 7000)")
    ap.add_argument("--generated", type=int, default=200, help="seeds of the generated-course row")
    ap.add_argument("--out", default="runs/robustness")
    ap.add_argument("--md", help="write the table to this markdown file")
    ap.add_argument("--only", help="run only rows whose name contains this")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a change to every row's scenario (as skibot's --set), to compare settings")
    ap.add_argument("--random", type=int, metavar="N",
                    help="instead of the table: N generated courses under random conditions")
    a = ap.parse_args()
    exe = skibot()
    if a.random is not None:
        first = 7000 if a.first is None else a.first
        report = random_runs(exe, a.random, first, os.path.join(a.out, "random"), a.set)
        sys.exit(1 if report["errors"] else 0)
    if a.first is None:
        a.first = 1000
    rows = []
    for i, (name, sets) in enumerate(ROWS):
        if a.only and a.only not in name:
            continue
        out = os.path.join(a.out, "row%02d" % i)
        r = row(exe, name, a.set + sets, a.seeds, a.first, out, a.generated)
        rows.append(r)
        print(json.dumps(r), flush=True)
    table = markdown(rows, a.seeds, a.first, a.generated)
    if a.set:
        table += "With " + ", ".join("`--set %s`" % x for x in a.set) + " on every row.\n"
    print(table)
    if a.md:
        with open(a.md, "w") as f:
            f.write(table)


if __name__ == "__main__":
    main()
