"""Joint transforms of the Human 36 body, as tf publishes them: parent link -> child link.

Every URDF joint is revolute with ``rpy="0 0 0"`` (:mod:`fes_sim.body.urdf`),
so the transform from its parent link to its child link at angle q is the
constant translation of the joint origin (m) and the rotation by q about the
joint axis: the unit quaternion (x, y, z, w) = (axis sin(q/2), cos(q/2)).
That is what robot_state_publisher computes from ``joint_states``; here it is
one compiled loop per published sample.

:func:`tf_period_steps` turns a rate in simulated time into a whole number of
exchange steps, so that every transform is stamped on the step grid.
"""

import math
from typing import Optional, Sequence

from numba import njit
import numpy as np

from fes_sim.body.anthropometry import Anthropometry
from fes_sim.body.urdf import joint_placements

# Frame of the world when the pelvis is a free flyer (its pose comes from q[:7]).
WORLD_FRAME = 'world'


class JointTransforms:
    """The parent -> child transform of each URDF joint, from the joint angles.

    Attributes, all in ``JOINT_NAMES`` order: ``joint_names``,
    ``parent_links``, ``child_links`` (tf frame ids), ``translations_m``
    (n, 3), ``axes`` (n, 3) unit joint axes in the parent frame.
    """

    def __init__(self, anthropometry: Anthropometry) -> None:
        placements = joint_placements(anthropometry)
        self.joint_names: tuple[str, ...] = tuple(p.spec.name for p in placements)
        self.parent_links: tuple[str, ...] = tuple(p.parent_link for p in placements)
        self.child_links: tuple[str, ...] = tuple(p.child_link for p in placements)
        self.translations_m = np.array([p.origin_m for p in placements], dtype=float)
        self.axes = np.array([p.spec.axis for p in placements], dtype=float)
        self.axes /= np.linalg.norm(self.axes, axis=1)[:, None]

    def rotations(self, angles_rad: np.ndarray, index: Optional[Sequence[int]] = None,
                  out: Optional[np.ndarray] = None) -> np.ndarray:
        """Quaternions (x, y, z, w), shape (m, 4), of the joints ``index`` (default all).

        angles_rad (m,): the angles of those joints (rad). ValueError if a
        shape differs or an angle is not finite.
        """
        axes = self.axes if index is None else self.axes[np.asarray(index, dtype=np.int64)]
        angles = np.asarray(angles_rad, dtype=float)
        if angles.shape != (len(axes),):
            raise ValueError(f'joint transforms: {angles.shape} angles for {len(axes)} joints')
        if out is None:
            out = np.empty((len(axes), 4))
        if not _quaternions_into(axes, angles, out):
            raise ValueError(f'joint transforms: angles not finite: {angles}')
        return out

    def subset(self, index: Sequence[int]) -> 'JointTransforms':
        """Return the transforms of the joints ``index`` alone, in that order.

        A publisher of some joints calls :meth:`rotations` of the subset at
        every sample, without an index.
        """
        index = np.asarray(index, dtype=np.int64)
        sub = object.__new__(JointTransforms)
        sub.joint_names = tuple(self.joint_names[i] for i in index)
        sub.parent_links = tuple(self.parent_links[i] for i in index)
        sub.child_links = tuple(self.child_links[i] for i in index)
        sub.translations_m = self.translations_m[index]
        sub.axes = self.axes[index]
        return sub


@njit(cache=True, nogil=True)
def _quaternions_into(axes, angles, out):
    """Fill ``out`` with the joint quaternions; return False if an angle is not finite.

    out[i] = (axes[i] sin(angles[i] / 2), cos(angles[i] / 2)). On False,
    ``out`` is unfinished.
    """
    for i in range(angles.shape[0]):
        if not math.isfinite(angles[i]):
            return False
        half = 0.5 * angles[i]
        s = math.sin(half)
        out[i, 0] = axes[i, 0] * s
        out[i, 1] = axes[i, 1] * s
        out[i, 2] = axes[i, 2] * s
        out[i, 3] = math.cos(half)
    return True


# The compiled function the body node's /tf output calls (fes-sim run checks numba's cache).
TF_KERNELS = (_quaternions_into,)


def tf_period_steps(rate_hz: float, step_s: float) -> int:
    """Exchange steps between two /tf samples at ``rate_hz`` (simulated time); 0 = off.

    The period 1 / rate is rounded to the nearest whole number of steps, at
    least one (a rate above 1 / step_s publishes every step). ValueError if
    the rate is negative or not finite.
    """
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, (int, float)) or \
            not math.isfinite(rate_hz) or rate_hz < 0.0:
        raise ValueError(f'tf_rate must be a finite number >= 0 (Hz), got {rate_hz!r}')
    if rate_hz == 0.0:
        return 0
    return max(1, round(1.0 / (rate_hz * step_s)))
