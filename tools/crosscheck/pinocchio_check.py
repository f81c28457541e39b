"""Cross-check skibot's lateral-plane dynamics against Pinocchio on the exported URDF.

Usage: python3 pinocchio_check.py DIR
DIR holds model.urdf (from `skibot model export --format urdf`) and cases.json, written by the
tests (`crosscheck` of skibot-model, `replay` of skibot-sim; the same cases the MuJoCo check
reads). Pinocchio's composite rigid body algorithm gives the mass matrix and its recursive
Newton-Euler algorithm the bias forces and the inverse dynamics, on the URDF's linkage legs;
the motors' rotor inertias come from the URDF's transmissions (`reflectedInertia`, URDF has no
armature) on the knee hinges and the torso, constant there. Both are reduced to skibot's six
coordinates (`linkage.py`), which gives the extension's configuration-dependent rotor inertia
and its velocity term. Exits non-zero, naming the worst case, when a check fails.
"""
import json
import sys
import xml.etree.ElementTree as ET

import numpy as np
from linkage import Linkage
from report import case_fails, finish
import pinocchio as pin


def rotor_inertias(path, model):
    """The joint-space diagonal of rotor inertias from the URDF's transmissions."""
    arm = np.zeros(model.nv)
    for t in ET.parse(path).getroot().iter("transmission"):
        joint = t.find("joint").get("name")
        arm[model.idx_vs[model.getJointId(joint)]] = float(t.find("reflectedInertia").get("value"))
    return arm


def main(d):
    path = f"{d}/model.urdf"
    model = pin.buildModelFromUrdf(path)
    data = model.createData()
    index = lambda n: model.idx_vs[model.getJointId(n)]
    segment = -float(model.jointPlacements[model.getJointId("left_knee_inner")].translation[2])
    link = Linkage(model.nv, index, segment)
    arm = np.diag(rotor_inertias(path, model))
    cases = json.load(open(f"{d}/cases.json"))
    spec = cases["tolerances"]
    worst = {"forward": 0.0, "inverse": 0.0, "com": 0.0}
    total_mass = sum(i.mass for i in model.inertias)
    for i, c in enumerate(cases["cases"]):
        model.gravity.linear = np.array([0.0, c["field"][0], c["field"][1]])
        q, v, G, h = link.state(c["q"], c["qd"])
        m = pin.crba(model, data, q)
        m = np.triu(m) + np.triu(m, 1).T + arm
        bias = pin.rnea(model, data, q, v, np.zeros(model.nv))
        m_r, b_r = Linkage.reduce(m, bias, G, h)
        qdd = np.linalg.solve(m_r, np.array(c["tau"]) - b_r)
        err_f = np.max(np.abs(qdd - np.array(c["qdd"])))
        worst["forward"] = max(worst["forward"], err_f)
        a = G @ np.array(c["qdd_in"]) + h
        tau = G.T @ (pin.rnea(model, data, q, v, a) + arm @ a)
        err_i = np.max(np.abs(tau - np.array(c["tau_inv"])))
        worst["inverse"] = max(worst["inverse"], err_i)
        com = pin.centerOfMass(model, data, q)
        err_c = max(abs(com[1] - c["com"][0]), abs(com[2] - c["com"][1]))
        worst["com"] = max(worst["com"], err_c)
        if case_fails(i, (err_f, err_i, err_c), spec, c["qdd"], qdd, "pinocchio"):
            return 1
    return finish("pinocchio", pin.__version__, cases, worst, total_mass)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
