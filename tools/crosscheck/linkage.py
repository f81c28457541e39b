"""skibot's six coordinates on the exported models' linkage legs (both cross-checks use it).

skibot's coordinates are the pelvis `y`, `z`, roll, the two leg extensions `e` and the torso
angle. The exported MJCF and URDF carry each leg as the linkage it is: a thigh hinge at the hip
(`*_knee`, the knee angle `q` with `e = 2 l cos q`, where the motor's rotor inertia sits), a
shank hinge (`*_knee_inner = -2 q`) and the foot (`*_foot = q`). This module maps a state of
skibot's coordinates to the engine's and gives the Jacobian `G` of the map, so that an engine's
mass matrix `M` and bias forces `b` reduce to skibot's coordinates exactly:
`M_r = G^T M G`, `b_r = G^T (M h + b)`, where `h` is the acceleration that the map's curvature
adds (`d2q/de2 e_dot^2`). The couplings' constraint forces do no work along `G` and drop out.
"""
import numpy as np

# skibot's generalised coordinates, in its order
SKIBOT = ["pelvis_y", "pelvis_z", "pelvis_roll", "left_extension", "right_extension", "torso"]
LEGS = [("left", 3), ("right", 4)]


class Linkage:
    """The map from skibot's coordinates to an engine's. `index` gives the engine's velocity
    index of a joint name; `segment` is the legs' segment length `l` read from the model."""

    def __init__(self, nv, index, segment):
        self.nv = nv
        self.l = segment
        self.base = [(k, index(n)) for k, n in enumerate(SKIBOT) if "extension" not in n]
        self.legs = [
            (k, index(f"{side}_knee"), index(f"{side}_knee_inner"), index(f"{side}_foot"))
            for side, k in LEGS
        ]

    def state(self, q, qd):
        """The engine's position and velocity, the Jacobian `G` (nv x 6) and the curvature
        acceleration `h` at skibot's state `q`, `qd`."""
        qf = np.zeros(self.nv)
        G = np.zeros((self.nv, 6))
        h = np.zeros(self.nv)
        for k, i in self.base:
            qf[i] = q[k]
            G[i, k] = 1.0
        four_l2 = 4.0 * self.l * self.l
        for k, knee, inner, foot in self.legs:
            e = q[k]
            angle = np.arccos(e / (2.0 * self.l))
            g1 = -1.0 / np.sqrt(four_l2 - e * e)
            g2 = -e / (four_l2 - e * e) ** 1.5
            for i, c in ((knee, 1.0), (inner, -2.0), (foot, 1.0)):
                qf[i] = c * angle
                G[i, k] = c * g1
                h[i] = c * g2 * qd[k] * qd[k]
        return qf, G @ np.asarray(qd), G, h

    @staticmethod
    def reduce(M, bias, G, h):
        """skibot's mass matrix and bias forces from the engine's."""
        return G.T @ M @ G, G.T @ (M @ h + bias)
