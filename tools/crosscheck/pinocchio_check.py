"""Cross-check skibot's lateral-plane dynamics against Pinocchio on the exported URDF.

Usage: python3 pinocchio_check.py DIR
DIR holds model.urdf (from `skibot model export --format urdf`) and cases.json, written by the
test `crosscheck` of skibot-model (the same cases the MuJoCo check reads). Pinocchio's composite
rigid body algorithm gives the mass matrix and its recursive Newton-Euler algorithm the bias
forces and the inverse dynamics. The knees' reflected rotor inertia depends on the leg
extension, which URDF cannot express: each case adds skibot's armature at that state to the
mass matrix's diagonal and removes skibot's velocity term of the configuration-dependent
armature from the applied forces (that term is checked by the energy-conservation test).
Exits non-zero, naming the worst case, when a check fails.
"""
import json
import sys

import numpy as np
from report import case_fails, finish
import pinocchio as pin

# skibot's generalised coordinates, in its order
JOINTS = ["pelvis_y", "pelvis_z", "pelvis_roll", "left_extension", "right_extension", "torso"]


def main(d):
    model = pin.buildModelFromUrdf(f"{d}/model.urdf")
    data = model.createData()
    # skibot index -> Pinocchio velocity index
    idx = [model.idx_vs[model.getJointId(n)] for n in JOINTS]
    cases = json.load(open(f"{d}/cases.json"))
    spec = cases["tolerances"]
    worst = {"forward": 0.0, "inverse": 0.0, "com": 0.0}
    total_mass = sum(i.mass for i in model.inertias)

    def to_pin(v):
        out = np.zeros(model.nv)
        out[idx] = v
        return out

    def from_pin(v):
        return np.asarray(v)[idx]

    for i, c in enumerate(cases["cases"]):
        model.gravity.linear = np.array([0.0, c["field"][0], c["field"][1]])
        q, v = to_pin(c["q"]), to_pin(c["qd"])
        arm = np.diag(to_pin(c["armature"]))
        m = pin.crba(model, data, q)
        m = np.triu(m) + np.triu(m, 1).T + arm
        bias = pin.rnea(model, data, q, v, np.zeros(model.nv))
        applied = to_pin(np.array(c["tau"]) - np.array(c["armature_velocity_force"]))
        qdd = from_pin(np.linalg.solve(m, applied - bias))
        err_f = np.max(np.abs(qdd - np.array(c["qdd"])))
        worst["forward"] = max(worst["forward"], err_f)
        a = to_pin(c["qdd_in"])
        tau = from_pin(pin.rnea(model, data, q, v, a) + arm @ a)
        expect = np.array(c["tau_inv"]) - np.array(c["armature_velocity_force"])
        err_i = np.max(np.abs(tau - expect))
        worst["inverse"] = max(worst["inverse"], err_i)
        com = pin.centerOfMass(model, data, q)
        err_c = max(abs(com[1] - c["com"][0]), abs(com[2] - c["com"][1]))
        worst["com"] = max(worst["com"], err_c)
        if case_fails(i, (err_f, err_i, err_c), spec, c["qdd"], qdd, "pinocchio"):
            return 1
    return finish("pinocchio", pin.__version__, cases, worst, total_mass)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
