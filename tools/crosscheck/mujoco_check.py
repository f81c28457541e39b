"""Cross-check skibot's lateral-plane dynamics against MuJoCo on the exported model.

Usage: python3 mujoco_check.py DIR
DIR holds model.xml (from `skibot model export --format mjcf`) and cases.json, written by the
tests (`crosscheck` of skibot-model, `replay` of skibot-sim). Each case gives a state, applied
forces and an acceleration field, with skibot's forward-dynamics accelerations and
inverse-dynamics forces. The exported legs are linkages whose knee hinges carry the motors'
constant armature, so the configuration-dependent rotor inertia on the extension and its
velocity term come from MuJoCo's own mass matrix and bias forces, reduced to skibot's six
coordinates (`linkage.py`). Exits non-zero, naming the worst case, when a check fails.
"""
import json
import sys

import mujoco
import numpy as np
from linkage import Linkage
from report import case_fails, finish


def main(d):
    model = mujoco.MjModel.from_xml_path(f"{d}/model.xml")
    data = mujoco.MjData(model)
    link = Linkage(
        model.nv,
        lambda n: int(model.jnt_dofadr[model.joint(n).id]),
        -float(model.body("left_shank").pos[2]),
    )
    cases = json.load(open(f"{d}/cases.json"))
    spec = cases["tolerances"]
    worst = {"forward": 0.0, "inverse": 0.0, "com": 0.0}
    total_mass = float(model.body_subtreemass[0])
    M = np.zeros((model.nv, model.nv))
    for i, c in enumerate(cases["cases"]):
        model.opt.gravity[:] = [0.0, c["field"][0], c["field"][1]]
        qf, vf, G, h = link.state(c["q"], c["qd"])
        data.qpos[:] = qf
        data.qvel[:] = vf
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, M)
        m_r, b_r = Linkage.reduce(M, data.qfrc_bias.copy(), G, h)
        qdd = np.linalg.solve(m_r, np.array(c["tau"]) - b_r)
        err_f = np.max(np.abs(qdd - np.array(c["qdd"])))
        worst["forward"] = max(worst["forward"], err_f)
        com = data.subtree_com[0]
        err_c = max(abs(com[1] - c["com"][0]), abs(com[2] - c["com"][1]))
        worst["com"] = max(worst["com"], err_c)
        # inverse: MuJoCo's own inverse dynamics at the linkage's accelerations, reduced
        data.qacc[:] = G @ np.array(c["qdd_in"]) + h
        mujoco.mj_inverse(model, data)
        tau = G.T @ (data.qfrc_inverse + data.qfrc_constraint)
        err_i = np.max(np.abs(tau - np.array(c["tau_inv"])))
        worst["inverse"] = max(worst["inverse"], err_i)
        if case_fails(i, (err_f, err_i, err_c), spec, c["qdd"], qdd, "mujoco"):
            return 1
    return finish("mujoco", mujoco.__version__, cases, worst, total_mass)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
