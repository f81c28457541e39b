"""Cross-check skibot's lateral-plane dynamics against MuJoCo on the exported model.

Usage: python3 mujoco_check.py DIR
DIR holds model.xml (from `skibot model export --format mjcf`) and cases.json, written by the
test `crosscheck_mujoco` of skibot-model. Each case gives a state, applied forces and an
acceleration field, with skibot's forward-dynamics accelerations and inverse-dynamics forces.
The knees' reflected rotor inertia depends on the leg extension, which MJCF cannot express: each
case sets MuJoCo's armature to skibot's value at that state and removes skibot's velocity term
of the configuration-dependent armature from the applied forces (that term is checked by the
energy-conservation test instead). Exits non-zero, naming the worst case, when a check fails.
"""
import json
import sys

import mujoco
import numpy as np
from report import case_fails, finish


def main(d):
    model = mujoco.MjModel.from_xml_path(f"{d}/model.xml")
    data = mujoco.MjData(model)
    cases = json.load(open(f"{d}/cases.json"))
    spec = cases["tolerances"]
    worst = {"forward": 0.0, "inverse": 0.0, "com": 0.0}
    total_mass = float(model.body_subtreemass[0])
    for i, c in enumerate(cases["cases"]):
        model.opt.gravity[:] = [0.0, c["field"][0], c["field"][1]]
        model.dof_armature[:] = c["armature"]
        data.qpos[:] = c["q"]
        data.qvel[:] = c["qd"]
        applied = np.array(c["tau"]) - np.array(c["armature_velocity_force"])
        data.qfrc_applied[:] = applied
        mujoco.mj_forward(model, data)
        err_f = np.max(np.abs(data.qacc - np.array(c["qdd"])))
        worst["forward"] = max(worst["forward"], err_f)
        com = data.subtree_com[0]
        err_c = max(abs(com[1] - c["com"][0]), abs(com[2] - c["com"][1]))
        worst["com"] = max(worst["com"], err_c)
        data.qacc[:] = c["qdd_in"]
        mujoco.mj_inverse(model, data)
        expect = np.array(c["tau_inv"]) - np.array(c["armature_velocity_force"])
        err_i = np.max(np.abs(data.qfrc_inverse - expect))
        worst["inverse"] = max(worst["inverse"], err_i)
        if case_fails(i, (err_f, err_i, err_c), spec, c["qdd"], data.qacc, "mujoco"):
            return 1
    return finish("mujoco", mujoco.__version__, cases, worst, total_mass)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
