#!/usr/bin/env python3
"""MuJoCo stepping skibot's exported model beside skibot's own plant, measured in one run.

    python3 tools/bench_mujoco.py [--steps 200000]

Exports the model (`skibot model export --format mjcf`, the robot as built, RK4 at 1 ms), times
`mujoco.mj_step` on it over `--steps` steps in one call (the best of five batches), then runs skibot's
`plant` benchmark (`cargo bench -p skibot-sim --bench tick -- plant`: one 1 ms tick of the plant,
two sub-steps with its contacts, under a fixed motor command) and prints both and their ratio.
The exported model is the multibody alone (no snow contact, no skis' path model), so MuJoCo does
less work per step than the plant: the ratio is an upper bound on how much faster an engine
would be on the same model.
"""

import argparse
import os
import re
import subprocess
import sys
import time

from skibot_exe import skibot


def mujoco_step_us(xml, steps):
    import mujoco

    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    best = float("inf")
    for _ in range(5):
        # the legs at the nominal extension (the linkage's knees bent, not straight)
        mujoco.mj_resetDataKeyframe(m, d, m.key("nominal").id)
        t0 = time.perf_counter()
        # all the steps in one call: no Python between them
        mujoco.mj_step(m, d, nstep=steps)
        best = min(best, (time.perf_counter() - t0) / steps * 1e6)
    return best, m.opt.timestep


def plant_tick_us(root):
    out = subprocess.run(
        ["cargo", "bench", "-p", "skibot-sim", "--bench", "tick", "--", "plant"],
        cwd=root, capture_output=True, text=True,
    )
    if out.returncode != 0:
        sys.exit(out.stderr)
    # divan: "plant  fastest | slowest | median | mean ..."
    for line in out.stdout.splitlines():
        if "plant" in line:
            vals = re.findall(r"([0-9.]+)\s*(ns|µs|us|ms)", line)
            if len(vals) >= 3:
                v, unit = vals[2]
                return float(v) * {"ns": 1e-3, "µs": 1.0, "us": 1.0, "ms": 1e3}[unit]
    sys.exit("no plant benchmark in:\n" + out.stdout)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=200000)
    a = ap.parse_args()
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
    xml = subprocess.run([skibot(), "model", "export", "--format", "mjcf"], capture_output=True, text=True, check=True).stdout
    mj, dt = mujoco_step_us(xml, a.steps)
    plant = plant_tick_us(root)
    print("MuJoCo mj_step on the exported model (%.4f s step, multibody only): %.3f us a step" % (dt, mj))
    print("skibot plant, one %.4f s tick (two sub-steps, contacts, path): %.3f us (median)" % (dt, plant))
    print("ratio plant / MuJoCo: %.2f" % (plant / mj))


if __name__ == "__main__":
    main()
