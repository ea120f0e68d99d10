"""A scenario's muscle paths with their rest lengths, and their binding to a Body.

:class:`MusclePaths` is what a scenario's ``geometry: lower_limb.yaml``
gives (the PathGeometry of its muscles and each muscle's L0);
:class:`BodyPaths` binds it to one Body's state vectors for the engine and
the nodes, the counterparts of :class:`fes_sim.body.geometry.MuscleGeometry`
and :class:`fes_sim.body.geometry.BodyGeometry` for path geometry.
"""

from typing import Any, Sequence

import numpy as np

from fes_sim.body.paths.geometry import PathGeometry
from fes_sim.body.paths.kernels import moving_parts, path_joint_torques, path_strains
from fes_sim.body.urdf import JOINT_NAMES


class MusclePaths:
    """A scenario's path geometry: the PathGeometry of its muscles and their rest lengths.

    rest_lengths_m (n_m,), m: each muscle's L0, eps = L / L0 - 1 (the
    scenario's l0 of each muscle, by default that of
    :func:`fes_sim.scenario.path_muscles.demar_parameters`). ``muscle_names``
    in the scenario's order. :meth:`for_body` binds it to a Body, as
    :meth:`fes_sim.body.geometry.MuscleGeometry.for_body` does.
    """

    def __init__(self, geometry: PathGeometry, rest_lengths_m: Sequence[float]) -> None:
        l0 = np.array(rest_lengths_m, dtype=float)
        if l0.shape != (len(geometry.muscle_names),) or not np.all(np.isfinite(l0)) \
                or not np.all(l0 > 0.0):
            raise ValueError(f'rest_lengths_m must be {len(geometry.muscle_names)} finite '
                             f'lengths > 0 (m), got {rest_lengths_m!r}')
        self.geometry = geometry
        self.muscle_names = geometry.muscle_names
        self.rest_length_m = l0

    def for_body(self, body: Any) -> 'BodyPaths':
        """Bind the paths to a Body's state vectors (see :class:`BodyPaths`)."""
        return BodyPaths(self, body)


class BodyPaths:
    """:class:`MusclePaths` bound to one Body: takes its q, v (nq,), (nv,) directly.

    The counterpart of :class:`fes_sim.body.geometry.BodyGeometry` for path
    geometry: :meth:`kinematics` gives (eps, deps/dt), :meth:`torques` the
    muscle torques on the free and held joints at the Body's q, both through
    the compiled :func:`path_strains` and :func:`path_joint_torques` that the
    engine's compiled sides call. ``path_terms`` holds their fixed arguments:
    (ints, floats, L0 (n_m,) m, free columns, held columns, posture (36,) rad,
    base_q, base_v).
    """

    def __init__(self, paths: MusclePaths, body: Any) -> None:
        if paths.geometry.anthropometry != body.anthropometry:
            raise ValueError('BodyPaths: the paths are scaled to another subject than the body')
        self.paths = paths
        self.body = body
        self.muscle_names = paths.muscle_names
        self.free_joint_names = body.free_joint_names
        self.held_joint_names = body.held_joint_names
        q0, _ = body.initial_state()
        ints, floats = paths.geometry.packed
        self.path_terms = (ints, floats, paths.rest_length_m, body.free_joint_index,
                           body.held_joint_index, body.joint_positions(q0),
                           body.nq - body.n_free, body.nv - body.n_free)
        self._q0 = q0

    def moving_parts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(chain joints, muscles) that the Body's free joints move, and the muscles they do not.

        :func:`moving_parts` of the paths on the free joints; int64 arrays.
        """
        joints, muscles = moving_parts(self.paths.geometry.arrays, self.body.free_joint_index)
        fixed = np.setdiff1d(np.arange(len(self.muscle_names)), muscles).astype(np.int64)
        return joints, muscles, fixed

    def affine_terms(self) -> None:
        """None: path moment arms depend on the joint angles (no affine form)."""
        return None

    def joint_vectors(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """All 36 joint angles (rad) and rates (rad/s) from the Body's q, v (new arrays)."""
        return self.body.joint_positions(q), self.body.joint_velocities(v)

    def kinematics(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(eps, deps/dt), each (n_muscles,), from the Body's q (nq,) and v (nv,)."""
        return self.kinematics_of_joints(*self.joint_vectors(q, v))

    def kinematics_of_joints(self, position: np.ndarray, velocity: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
        """(eps, deps/dt), each (n_muscles,), from all 36 joint angles (rad) and rates."""
        ints, floats, l0 = self.path_terms[:3]
        position = np.ascontiguousarray(position, dtype=float)
        velocity = np.ascontiguousarray(velocity, dtype=float)
        eps = np.empty(len(l0))
        deps = np.empty(len(l0))
        arms = np.zeros((len(l0), len(JOINT_NAMES)))
        if path_strains(ints, floats, l0, position, velocity, eps, deps, arms):
            raise ValueError('muscle paths: two consecutive active points coincide')
        return eps, deps

    def torques(self, forces_n: np.ndarray,
                q: 'np.ndarray | None' = None) -> tuple[np.ndarray, np.ndarray]:
        """(tau on free joints (n_free,), tau on held joints (n_held,)), N m.

        At the Body's q (default: its initial posture).
        """
        ints, floats, _, free, held = self.path_terms[:5]
        position = self.body.joint_positions(self._q0 if q is None else q)
        tau_free = np.empty(len(free))
        tau_held = np.empty(len(held))
        if path_joint_torques(ints, floats, np.ascontiguousarray(forces_n, dtype=float),
                              position, free, held, tau_free, tau_held):
            raise ValueError('muscle paths: two consecutive active points coincide')
        return tau_free, tau_held
