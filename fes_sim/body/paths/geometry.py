"""PathGeometry: the muscle paths of both legs on one subject, and their compiled evaluation.

Built from the lower-limb file (:mod:`fes_sim.body.paths.config`), it holds
the path model (:mod:`fes_sim.body.paths.model`) and the flat arrays of the
kernels (:mod:`fes_sim.body.paths.kernels`), and evaluates lengths, rates,
moment arms, strains and torques from all 36 joint angles; it also scales
the source model's muscle properties to the subject.

The knee of the source model is not a pure hinge: the tibia origin
translates in the femur frame as two splines of the knee angle (Yamaguchi &
Zajac 1989, as implemented in gait2392). The rigid-body dynamics of fes_sim
use a hinge at the knee centre; the path chain adds the source model's knee
translation (scaled with the femur) to the knee joint, so that tibia and
foot points move relative to femur points as in the source model and the
knee moment arms follow its curves (without it they differ by up to 2 cm).
The path chain's shank then lies off the hinge shank of the dynamics and
the URDF by 5 mm at full extension, 1 cm at 60 deg, 2 cm at 90 deg and 3 cm
at 120 deg of flexion (docs/lower_limb.md).
"""

import copy
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from fes_sim.body.anthropometry import Anthropometry, SIDES
from fes_sim.body.paths.config import (DEFAULT_CONFIG, number, parse_paths, read_config,
                                       SOURCE_COORDINATES)
from fes_sim.body.paths.kernels import MAX_DEPTH, pack, path_kinematics_packed, PathArrays
from fes_sim.body.paths.model import (MusclePathSpec, MuscleProperties, ScaledProperties,
                                      SegmentScales, source_anthropometry, SourceModel)
from fes_sim.body.paths.spline import JointFunction
from fes_sim.body.urdf import JOINT_NAMES, joint_placements

# The joints of each leg's path chain, as ``{side}_{joint}``.
LEG_JOINTS = ('hip_flexion', 'hip_rotation', 'hip_adduction', 'knee', 'ankle_dorsiflexion',
              'ankle_inversion')

# Geometries built in this process, by (repr of the mapping, subject), oldest first, and how
# many are kept [chosen: a sweep or a study uses a few subjects and muscle sets at a time].
_BUILT: dict = {}
BUILT_GEOMETRIES_KEPT = 16


class PathGeometry:
    """Muscle paths of both legs, scaled to one subject, with a compiled evaluation.

    Build with :meth:`from_config` / :meth:`from_yaml`. Attributes:
    ``muscle_names``, ``paths`` (MusclePathSpec per muscle), ``properties``
    (source MuscleProperties per muscle), ``scales`` (SegmentScales),
    ``anthropometry``, ``source``, ``arrays`` (PathArrays for
    :func:`path_kinematics`), ``packed`` ((ints, floats) for
    :func:`path_kinematics_packed`), ``joint_names`` (JOINT_NAMES: the order of q, v
    and of the moment-arm columns).
    """

    def __init__(self, paths: Sequence[MusclePathSpec], properties: Sequence[MuscleProperties],
                 anthropometry: Anthropometry, source: SourceModel,
                 config: Mapping[str, Any]) -> None:
        if not paths:
            raise ValueError('muscles: at least one muscle is needed')
        self.paths: tuple[MusclePathSpec, ...] = tuple(paths)
        self.muscle_names: tuple[str, ...] = tuple(p.name for p in paths)
        if len(set(self.muscle_names)) != len(self.muscle_names):
            raise ValueError(f'muscles: a name is repeated in {list(self.muscle_names)}')
        self.properties: tuple[MuscleProperties, ...] = tuple(properties)
        self.anthropometry = anthropometry
        self.source = source
        self.config = config
        self.scales = SegmentScales.between(source, anthropometry)
        self.joint_names = JOINT_NAMES
        self.knee_translations = {side: self._knee_translation(side) for side in SIDES}
        self.arrays = self._build_arrays()
        self.packed = pack(self.arrays)

    # -- construction --
    @classmethod
    def from_config(cls, config: Mapping[str, Any],
                    anthropometry: Optional[Anthropometry] = None) -> 'PathGeometry':
        """From the lower-limb mapping (``source`` and ``muscles``); ValueError names a field.

        Built once per process for an equal mapping (by its ``repr``: the same
        keys in the same order, the same values and types) and subject: the
        result is shared, to be read and never changed (a sweep's cases, an
        environment's episodes, the scaled and unscaled geometry of one
        scenario build it again and again).
        """
        anthro = anthropometry if anthropometry is not None else Anthropometry.from_subject()
        key = (repr(config), anthro)
        built = _BUILT.get(key)
        if built is None:
            config = copy.deepcopy(config)
            source, paths, properties = parse_paths(config, anthro)
            built = cls(paths, properties, anthro, source, config)
            _BUILT[key] = built
            while len(_BUILT) > BUILT_GEOMETRIES_KEPT:
                _BUILT.pop(next(iter(_BUILT)))
        return built

    @classmethod
    def from_yaml(cls, path: 'str | Path' = DEFAULT_CONFIG,
                  anthropometry: Optional[Anthropometry] = None) -> 'PathGeometry':
        """From a lower-limb YAML file (default config/lower_limb.yaml)."""
        return cls.from_config(read_config(path), anthropometry)

    def _knee_translation(self, side: str) -> tuple[Optional[JointFunction], ...]:
        """Return the source knee translation in the thigh frame, minus the hinge origin (m).

        delta(q) = s_femur * map(t(-q)) - knee origin: x from the source x,
        z from the source y; y (the source z) is zero.
        """
        s = self.scales.femur
        knee = self.anthropometry.segment(f'{side}_shank').joint_origin_m
        joint = f'{side}_knee'
        sign = SOURCE_COORDINATES['knee_angle'][1]
        return (JointFunction(joint, *self.source.knee_x, sign, s, -knee[0]), None,
                JointFunction(joint, *self.source.knee_y, sign, s, -knee[2]))

    def _build_arrays(self) -> PathArrays:
        placements = {p.spec.name: p for p in joint_placements(self.anthropometry)}
        chain = [f'{side}_{j}' for side in SIDES for j in LEG_JOINTS]
        chain.sort(key=JOINT_NAMES.index)
        index = {name: k for k, name in enumerate(chain)}
        child_of = {placements[n].child_link: n for n in chain}
        funcs: list[JointFunction] = []

        def add(f: JointFunction) -> int:
            funcs.append(f)
            return len(funcs) - 1

        n_j = len(chain)
        j_parent = np.full(n_j, -1, dtype=np.int64)
        j_trans = np.full((n_j, 3), -1, dtype=np.int64)
        j_anc = np.full((n_j, MAX_DEPTH), -1, dtype=np.int64)
        for k, name in enumerate(chain):
            parent_link = placements[name].parent_link
            j_parent[k] = index[child_of[parent_link]] if parent_link in child_of else -1
            if name.endswith('_knee'):
                side = name.split('_', 1)[0]
                for axis, f in enumerate(self.knee_translations[side]):
                    if f is not None:
                        j_trans[k, axis] = add(f)
            anc, j = [], k
            while j >= 0:
                anc.append(j)
                j = int(j_parent[j])
            j_anc[k, :len(anc)] = anc
        points = [p for path in self.paths for p in path.points]

        def frame(segment: str) -> int:
            if segment == 'pelvis':
                return -1
            if segment not in child_of:
                raise ValueError(f'path point on segment {segment!r}: not a leg segment')
            return index[child_of[segment]]

        p_spline = np.full((len(points), 3), -1, dtype=np.int64)
        p_cond = np.full(len(points), -1, dtype=np.int64)
        p_lo = np.zeros(len(points))
        p_hi = np.zeros(len(points))
        for i, p in enumerate(points):
            if p.moving is not None:
                for k, f in enumerate(p.moving):
                    p_spline[i, k] = add(f)
            if p.active is not None:
                p_cond[i] = index[p.active[0]]
                p_lo[i], p_hi[i] = p.active[1], p.active[2]
        coeffs = [f.coefficients() for f in funcs]
        starts = np.cumsum([0] + [len(f.knots) for f in funcs])[:-1]
        return PathArrays(
            j_q=np.array([JOINT_NAMES.index(n) for n in chain], dtype=np.int64),
            j_parent=j_parent,
            j_origin=np.array([placements[n].origin_m for n in chain], dtype=float),
            j_axis=np.array([placements[n].spec.axis for n in chain], dtype=float),
            j_trans=j_trans, j_anc=j_anc,
            p_frame=np.array([frame(p.segment) for p in points], dtype=np.int64),
            p_pos=np.array([p.position_m for p in points], dtype=float).reshape(-1, 3),
            p_spline=p_spline, p_cond=p_cond, p_lo=p_lo, p_hi=p_hi,
            m_start=np.cumsum([0] + [len(path.points) for path in self.paths]).astype(np.int64),
            s_knots=np.concatenate([np.asarray(f.knots, dtype=float) for f in funcs]),
            s_y=np.concatenate([np.asarray(f.values, dtype=float) for f in funcs]),
            s_b=np.concatenate([c[0] for c in coeffs]),
            s_c=np.concatenate([c[1] for c in coeffs]),
            s_d=np.concatenate([c[2] for c in coeffs]),
            s_start=starts.astype(np.int64),
            s_n=np.array([len(f.knots) for f in funcs], dtype=np.int64),
            s_joint=np.array([index[f.joint] for f in funcs], dtype=np.int64),
            s_sign=np.array([f.sign for f in funcs], dtype=float),
            s_gain=np.array([f.gain for f in funcs], dtype=float),
            s_offset=np.array([f.offset for f in funcs], dtype=float))

    # -- evaluation --
    def _check(self, name: str, x: Any) -> np.ndarray:
        arr = np.ascontiguousarray(x, dtype=float)
        if arr.shape != (len(JOINT_NAMES),):
            raise ValueError(f'{name} must have shape ({len(JOINT_NAMES)},) over JOINT_NAMES, '
                             f'got {arr.shape}')
        if not np.all(np.isfinite(arr)):
            raise ValueError(f'{name} must be finite, got {arr}')
        return arr

    def kinematics(self, q: np.ndarray, v: Optional[np.ndarray] = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lengths (n_m,) m, dL/dt (n_m,) m/s, moment arms (n_m, 36) m) at q, v (36,).

        v defaults to zeros. New arrays each call (the compiled kernel itself
        writes in place: :func:`path_kinematics`).
        """
        q = self._check('q', q)
        v = np.zeros(len(JOINT_NAMES)) if v is None else self._check('v', v)
        lengths = np.empty(len(self.paths))
        rates = np.empty(len(self.paths))
        arms = np.zeros((len(self.paths), len(JOINT_NAMES)))
        if path_kinematics_packed(q, v, *self.packed, lengths, rates, arms):
            raise ValueError('muscle paths: two consecutive active points coincide')
        return lengths, rates, arms

    def lengths(self, q: np.ndarray) -> np.ndarray:
        """Return the muscle-tendon lengths, m, (n_m,) at the joint angles q (36,), rad."""
        return self.kinematics(q)[0]

    def moment_arms(self, q: np.ndarray) -> np.ndarray:
        """Moment arms r = -dL/dq (n_m, 36), m, at q (36,), rad."""
        return self.kinematics(q)[2]

    def joint_torques(self, forces_n: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Joint torques tau = R(q)^T F (36,), N m, from muscle forces (n_m,), N."""
        forces = np.asarray(forces_n, dtype=float)
        if forces.shape != (len(self.paths),):
            raise ValueError(f'forces_n must have shape ({len(self.paths)},), got {forces.shape}')
        return self.moment_arms(q).T @ forces

    def reference_lengths(self, q: Optional[np.ndarray] = None) -> np.ndarray:
        """Path lengths at the reference posture (default: standing, all angles 0), m."""
        return self.lengths(np.zeros(len(JOINT_NAMES)) if q is None else q)

    def strains(self, q: np.ndarray, v: Optional[np.ndarray] = None,
                rest_lengths_m: Optional[np.ndarray] = None) -> tuple[np.ndarray, np.ndarray]:
        """(eps, deps/dt) (n_m,), 1 and 1/s: eps = (L - L0) / L0, what the muscle model takes.

        L0: ``rest_lengths_m`` (m), default the standing lengths, so eps = 0
        standing (the engine takes each muscle's l0 instead, by default that of
        :func:`fes_sim.scenario.path_muscles.demar_parameters`).
        """
        l0 = self.reference_lengths() if rest_lengths_m is None else np.asarray(
            rest_lengths_m, dtype=float)
        if l0.shape != (len(self.paths),) or not np.all(l0 > 0.0):
            raise ValueError(f'rest_lengths_m must be {len(self.paths)} lengths > 0, got {l0}')
        lengths, rates, _ = self.kinematics(q, v)
        return lengths / l0 - 1.0, rates / l0

    def scaled_properties(self, force_mass_exponent: float = 2.0 / 3.0
                          ) -> tuple[ScaledProperties, ...]:
        """Return the muscle properties scaled to this subject, per muscle.

        Force: F_max * (M / M_source) ** force_mass_exponent (default 2/3:
        geometric similarity, force ~ cross-section ~ length^2 ~ M^(2/3)).
        Optimal fibre and tendon slack lengths: times L_subject / L_source of
        the path at the reference posture (the rule of OpenSim's scale tool,
        which keeps their ratio to the muscle-tendon length).
        """
        exponent = number('force_mass_exponent', force_mass_exponent)
        if not 0.0 <= exponent <= 1.0:
            raise ValueError(f'force_mass_exponent must be in [0, 1], got {exponent!r}')
        f_scale = (self.anthropometry.mass_kg / self.source.mass_kg) ** exponent
        source = self.unscaled()
        l_subject = self.reference_lengths()
        l_source = source.reference_lengths()
        out = []
        for k, p in enumerate(self.properties):
            s = float(l_subject[k] / l_source[k])
            out.append(ScaledProperties(p.name, p.max_isometric_force_n * f_scale,
                                        p.optimal_fibre_length_m * s,
                                        p.tendon_slack_length_m * s, float(l_subject[k]),
                                        f_scale, s, p.pennation_at_optimal_rad))
        return tuple(out)

    def unscaled(self) -> 'PathGeometry':
        """Return the same paths on the source model's leg lengths (every segment scale 1).

        Hip width, femur and tibia lengths are the source model's: the
        reference for the length scale of the muscle properties.
        """
        return PathGeometry.from_config(self.config,
                                        source_anthropometry(self.source, self.anthropometry))
