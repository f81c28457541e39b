#!/usr/bin/env python3
"""Replay a run's logged states in MuJoCo and Pinocchio: the equations of motion's residual.

    python3 tools/crosscheck/replay_log.py RUN_DIR [--engine mujoco|pinocchio|both] [--tol N]

RUN_DIR is what `skibot run` wrote: log.csv and scenario.toml. The robot as simulated (the
scenario's robot as built) is exported with `skibot model export` into RUN_DIR (model.xml,
model.urdf) unless they are there already. Each log row gives the state (`q_*`, `qd_*`), the
acceleration field (`field_*`), and what the plant applied at that state (the replay columns:
accelerations `qdd_*`, generalised forces `gf_*` of the motors, joint friction and end stops,
each ski's contact force `fc_*` at its point `pc_*`; `docs/log.md`). The engine computes, on its
own model and with its own Jacobians of the contact points, the generalised forces that the
logged accelerations need and the accelerations that the logged forces give, both reduced to
skibot's six coordinates (`linkage.py`). Prints the largest residual, in N and as a fraction of
the robot's weight, and the largest acceleration difference; exits non-zero when a residual is
above `--tol` (default 1e-6 of the weight, the issue's bound).
"""
import argparse
import csv
import os
import subprocess
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from linkage import Linkage  # noqa: E402
from skibot_exe import skibot  # noqa: E402

AXES = ["y", "z", "roll", "el", "er", "torso"]


def rows(path):
    with open(path) as f:
        for r in csv.DictReader(f):
            v = {k: float(x) for k, x in r.items()}
            if any(np.isnan(v[f"qdd_{a}"]) for a in AXES):
                continue
            yield v


def state(r):
    q = np.array([r[f"q_{a}"] for a in AXES])
    qd = np.array([r[f"qd_{a}"] for a in AXES])
    qdd = np.array([r[f"qdd_{a}"] for a in AXES])
    gf = np.array([r[f"gf_{a}"] for a in AXES])
    contacts = [
        (side, np.array([0.0, r[f"pc_{k}_y"], r[f"pc_{k}_z"]]), np.array([0.0, r[f"fc_{k}_y"], r[f"fc_{k}_z"]]))
        for side, k in (("left", "l"), ("right", "r"))
    ]
    return q, qd, qdd, gf, contacts


class MuJoCo:
    name = "mujoco"

    def __init__(self, run):
        import mujoco

        self.mj = mujoco
        self.m = mujoco.MjModel.from_xml_path(os.path.join(run, "model.xml"))
        self.d = mujoco.MjData(self.m)
        self.link = Linkage(
            self.m.nv, lambda n: int(self.m.jnt_dofadr[self.m.joint(n).id]), -float(self.m.body("left_shank").pos[2])
        )
        self.mass = float(self.m.body_subtreemass[0])
        self.version = mujoco.__version__

    def equations(self, r):
        """(M_r, b_r, contact generalised forces, G, h) at the row's state."""
        mj, m, d = self.mj, self.m, self.d
        q, qd, _, _, contacts = state(r)
        m.opt.gravity[:] = [0.0, r["field_y"], r["field_z"]]
        qf, vf, G, h = self.link.state(q, qd)
        d.qpos[:] = qf
        d.qvel[:] = vf
        mj.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mj.mj_fullM(m, d, M)
        m_r, b_r = Linkage.reduce(M, d.qfrc_bias.copy(), G, h)
        fc = np.zeros(m.nv)
        jacp = np.zeros((3, m.nv))
        for side, p, f in contacts:
            mj.mj_jac(m, d, jacp, None, p, m.body(f"{side}_ski").id)
            fc += jacp.T @ f
        return m_r, b_r, G.T @ fc


class Pinocchio:
    name = "pinocchio"

    def __init__(self, run):
        import pinocchio as pin
        from pinocchio_check import rotor_inertias

        self.pin = pin
        path = os.path.join(run, "model.urdf")
        self.m = pin.buildModelFromUrdf(path)
        self.d = self.m.createData()
        index = lambda n: self.m.idx_vs[self.m.getJointId(n)]
        seg = -float(self.m.jointPlacements[self.m.getJointId("left_knee_inner")].translation[2])
        self.link = Linkage(self.m.nv, index, seg)
        self.arm = np.diag(rotor_inertias(path, self.m))
        self.mass = sum(i.mass for i in self.m.inertias)
        self.version = pin.__version__

    def equations(self, r):
        pin, m, d = self.pin, self.m, self.d
        q, qd, _, _, contacts = state(r)
        m.gravity.linear = np.array([0.0, r["field_y"], r["field_z"]])
        qf, vf, G, h = self.link.state(q, qd)
        M = pin.crba(m, d, qf)
        M = np.triu(M) + np.triu(M, 1).T + self.arm
        bias = pin.rnea(m, d, qf, vf, np.zeros(m.nv))
        m_r, b_r = Linkage.reduce(M, bias, G, h)
        pin.computeJointJacobians(m, d, qf)
        pin.updateFramePlacements(m, d)
        fc = np.zeros(m.nv)
        for side, p, f in contacts:
            jid = m.getJointId(f"{side}_foot")
            J = pin.getJointJacobian(m, d, jid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            o = d.oMi[jid].translation
            # a point's velocity: the joint origin's plus omega x (p - o)
            rx = p - o
            skew = np.array([[0, -rx[2], rx[1]], [rx[2], 0, -rx[0]], [-rx[1], rx[0], 0]])
            jp = J[:3] - skew @ J[3:]
            fc += jp.T @ f
        return m_r, b_r, G.T @ fc


def replay(engine, log, weight_tol):
    worst_res, worst_acc, n = 0.0, 0.0, 0
    weight = None
    for r in rows(log):
        q, qd, qdd, gf, _ = state(r)
        m_r, b_r, fc = engine.equations(r)
        tau = gf + fc
        residual = m_r @ qdd + b_r - tau
        acc = np.linalg.solve(m_r, tau - b_r)
        worst_res = max(worst_res, float(np.max(np.abs(residual))))
        worst_acc = max(worst_acc, float(np.max(np.abs(acc - qdd))))
        g = float(np.hypot(r["field_y"], r["field_z"]))
        weight = engine.mass * g if weight is None else max(weight, engine.mass * g)
        n += 1
    if n == 0:
        sys.exit(f"{log}: no row with the replay columns")
    frac = worst_res / weight
    print(
        f"{engine.name} {engine.version}: {n} logged states; residual max {worst_res:.2e} N "
        f"({frac:.1e} of the weight m |field| = {weight:.1f} N; bound {weight_tol:.0e}), "
        f"accelerations max |qdd - {engine.name}| {worst_acc:.2e}"
    )
    return 0 if frac <= weight_tol else 1


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run")
    ap.add_argument("--engine", choices=["mujoco", "pinocchio", "both"], default="both")
    ap.add_argument("--tol", type=float, default=1e-6, help="largest residual, as a fraction of the weight")
    a = ap.parse_args()
    scenario = os.path.join(a.run, "scenario.toml")
    for fmt, name in (("mjcf", "model.xml"), ("urdf", "model.urdf")):
        path = os.path.join(a.run, name)
        if not os.path.exists(path):
            args = [skibot(), "model", "export", "--format", fmt, "--out", path]
            if os.path.exists(scenario):
                args += ["--scenario", scenario]
            subprocess.run(args, check=True)
    engines = {"mujoco": [MuJoCo], "pinocchio": [Pinocchio], "both": [MuJoCo, Pinocchio]}[a.engine]
    log = os.path.join(a.run, "log.csv")
    return max(replay(e(a.run), log, a.tol) for e in engines)


if __name__ == "__main__":
    sys.exit(main())
