"""The lower-limb path kinematics in plain Python: the reference the compiled kernel is checked on.

:func:`reference_kinematics` recomputes what
:meth:`fes_sim.body.paths.geometry.PathGeometry.kinematics` gives with
homogeneous transforms over the path description, for the tests; not for
speed.
"""

import math
from typing import Sequence

import numpy as np

from fes_sim.body.paths.geometry import PathGeometry
from fes_sim.body.urdf import JOINT_NAMES, joint_placements


def _rotation(axis: Sequence[float], angle: float) -> np.ndarray:
    u = np.asarray(axis, dtype=float)
    k = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def reference_kinematics(geometry: PathGeometry, q: np.ndarray, v: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:meth:`PathGeometry.kinematics` in plain Python over the path description.

    Homogeneous transforms per joint, the derivative per point as
    a_j x (x - o_j) plus the joint's translation slope, summed over segments
    as u . (dx_b - dx_a). For testing the compiled kernel, not for speed.
    """
    placements = joint_placements(geometry.anthropometry)
    by_child = {p.child_link: p for p in placements}
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)

    def chain_to(link: str) -> list:
        out = []
        while link != 'pelvis':
            p = by_child[link]
            out.append(p)
            link = p.parent_link
        return out[::-1]

    def frame(link: str) -> tuple[np.ndarray, np.ndarray, list]:
        rot = np.eye(3)
        org = np.zeros(3)
        joints = []
        for p in chain_to(link):
            j = JOINT_NAMES.index(p.spec.name)
            local = np.asarray(p.origin_m, dtype=float)
            dlocal = np.zeros(3)
            if p.spec.name.endswith('_knee'):
                side = p.spec.name.split('_', 1)[0]
                for k, f in enumerate(geometry.knee_translations[side]):
                    if f is None:
                        continue
                    value, slope = f.evaluate(q[j])
                    local[k] += value
                    dlocal[k] = slope
            org = org + rot @ local
            axis = rot @ np.asarray(p.spec.axis, dtype=float)
            joints.append((j, org.copy(), axis, rot @ dlocal))
            rot = rot @ _rotation(p.spec.axis, q[j])
        return rot, org, joints

    n_m = len(geometry.paths)
    lengths = np.zeros(n_m)
    arms = np.zeros((n_m, len(JOINT_NAMES)))
    for m, path in enumerate(geometry.paths):
        xs, jac = [], []
        for point in path.points:
            if not point.is_active(q):
                continue
            rot, org, joints = frame(point.segment)
            local, moving = point.location(q)
            x = org + rot @ local
            d = np.zeros((len(JOINT_NAMES), 3))
            for j, o_j, a_j, t_j in joints:
                d[j] += np.cross(a_j, x - o_j) + t_j
            if moving is not None:
                d[JOINT_NAMES.index(moving[0])] += rot @ moving[1]
            xs.append(x)
            jac.append(d)
        grad = np.zeros(len(JOINT_NAMES))
        for k in range(len(xs) - 1):
            seg = xs[k + 1] - xs[k]
            length = float(np.linalg.norm(seg))
            lengths[m] += length
            grad += (jac[k + 1] - jac[k]) @ (seg / length)
        arms[m] = -grad
    return lengths, -(arms @ v), arms
