#!/usr/bin/env python3
"""The fault table of docs/faults.md: `skibot sweep` over rows of injected faults.

    python3 tools/faults.py --seeds 50 --first 1000 --out runs/faults [--md docs/faults.md]

Each row injects one fault into the default scenario through `[link]` (commands from the upper
level to the lower level lost, duplicated, reordered, delayed) or `[faults]` (windows of a GPS
outage, a camera blackout, a silent upper level, a stuck encoder, a lateral push). Nothing was
tuned on these rows; the watchdog's settings are the defaults of `[lower]`. Needs only the
Python standard library and a built `skibot` (found on PATH, or target/release/skibot).
"""

import argparse
import json
import os
import subprocess
import sys

from skibot_exe import skibot

ROWS = [
    ("none", []),
    ("10 % command loss", ["link.loss=0.1"]),
    ("30 % command loss", ["link.loss=0.3"]),
    ("50 % command loss", ["link.loss=0.5"]),
    ("30 % duplicated", ["link.duplicate=0.3"]),
    ("30 % reordered", ["link.reorder=0.3"]),
    ("50 ms latency", ["link.latency_ms=50.0"]),
    ("50 ms latency, 20 ms jitter, 30 % loss", ["link.latency_ms=50.0", "link.jitter_ms=20.0", "link.loss=0.3"]),
    ("GPS outage 3 s (from 6 s)", ["faults.gps_outage=[[6.0,9.0]]"]),
    ("camera blackout 1 s (from 6 s)", ["faults.camera_blackout=[[6.0,7.0]]"]),
    ("upper level silent 2 s (from 6 s)", ["faults.upper_silent=[[6.0,8.0]]"]),
    ("left knee encoder stuck 2 s (from 6 s)", ["faults.encoder_stuck=[[6.0,8.0]]"]),
    ("lateral push 100 N for 0.2 s (at 6 s)", ["faults.force_spike=[[6.0,6.2,100.0]]"]),
    ("lateral push 200 N for 0.2 s (at 6 s)", ["faults.force_spike=[[6.0,6.2,200.0]]"]),
    ("left force sensor +150 N for 0.5 s (at 6 s)", ["faults.force_sensor_spike=[[6.0,6.5,150.0]]"]),
    ("left force sensor reads 1e5 N for 0.5 s (at 6 s)", ["faults.force_sensor_spike=[[6.0,6.5,100000.0]]"]),
]


def row(exe, sets, seeds, first, out):
    args = [exe, "sweep", "--seeds", str(seeds), "--first", str(first), "--out", out, "--quiet"]
    for s in sets:
        args += ["--set", s]
    r = subprocess.run(args, capture_output=True, text=True)
    if r.returncode == 101 or "panicked" in r.stderr:
        sys.exit("a panic: " + " ".join(args) + "\n" + r.stderr)
    if r.returncode != 0:
        sys.exit(" ".join(args) + "\n" + r.stderr)
    with open(os.path.join(out, "sweep.json")) as f:
        return json.load(f)


def markdown(rows, seeds, first):
    lines = [
        "| fault | finished, all gates | fell | watchdog held (of them standing) | true CoP max, mean (b_sr) | time, mean |",
        "|---|---|---|---|---|---|",
    ]
    for name, s in rows:
        lines.append(
            "| %s | %d/%d | %d | %d (%d) | %.2f | %.2f s |"
            % (name, s["all_gates"], s["runs"], s["fell"], s["watchdog_runs"],
               s["watchdog_runs_standing"], s["max_zmp_deviation_ratio_mean"], s["time_s_mean"])
        )
    lines.append("")
    lines.append(
        "Seeds %d to %d; made by `python3 tools/faults.py --seeds %d --first %d`; no panic in any run."
        % (first, first + seeds - 1, seeds, first)
    )
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--first", type=int, default=1000)
    ap.add_argument("--out", default="runs/faults")
    ap.add_argument("--md", help="write the table into this file between the fault-table markers")
    a = ap.parse_args()
    exe = skibot()
    rows = []
    for i, (name, sets) in enumerate(ROWS):
        out = os.path.join(a.out, "row%02d" % i)
        rows.append((name, row(exe, sets, a.seeds, a.first, out)))
        print(name, "done", file=sys.stderr)
    table = markdown(rows, a.seeds, a.first)
    print(table)
    if a.md:
        begin, end = "<!-- fault-table -->", "<!-- /fault-table -->"
        text = open(a.md).read() if os.path.exists(a.md) else begin + "\n" + end + "\n"
        head, rest = text.split(begin, 1)
        _, tail = rest.split(end, 1)
        with open(a.md, "w") as f:
            f.write(head + begin + "\n" + table + end + tail)


if __name__ == "__main__":
    main()
