"""The DEMAR constants of a path muscle, from its source model's forces and lengths (the rule).

A muscle of a path geometry (``geometry: lower_limb.yaml``,
:mod:`fes_sim.body.paths`) has no seed Table 1 preset: its DEMAR f_m, k_m,
k_s, l_c0 and l0 follow from the source model's maximal isometric force,
optimal fibre length, tendon slack length and pennation scaled to the
subject (:meth:`fes_sim.body.paths.geometry.PathGeometry.scaled_properties`)
by :func:`demar_parameters`; :mod:`fes_sim.scenario.loading` takes them as
each muscle's defaults, which its ``params`` override.
"""

from dataclasses import dataclass

from fes_sim.body.paths.geometry import PathGeometry
from fes_sim.body.paths.model import ScaledProperties

# The seed's quadriceps (seed Table 1): the reference of the scaling rule of k_m.
SEED_F_M_N = 500.0
SEED_K_M_N_PER_M = 1e4
SEED_L_C0_M = 0.082
# Tendon strain at maximal isometric force (1): 3.3 % [Zajac 1989, Crit Rev Biomed Eng
# 17:359, the generic tendon of Hill-type musculotendon models].
TENDON_STRAIN_AT_F_MAX = 0.033
# Largest RK4 sub-step of the lower-limb muscles' DEMAR model (s) [chosen: 1 ms, the
# scenarios' exchange step, so one sub-step per step between pulses and command edges;
# against h = 1e-5 s the force stays within 3e-6 of its peak and the joint angles within
# 3e-6 rad on the 18-muscle, knee-extension and kick scenarios (test_engine_paths.py)].
# The seed's muscles keep 0.5 ms (fes_sim.muscle.family).
PATH_MUSCLE_H_MAX_S = 1e-3


@dataclass(frozen=True)
class DemarParameters:
    """The DEMAR parameters of one muscle scaled by :func:`demar_parameters` (SI units).

    f_m (N), k_m (N/m), k_s (N/m), l_c0 (m), l0 (m).
    """

    name: str
    f_m: float
    k_m: float
    k_s: float
    l_c0: float
    l0: float

    def overrides(self) -> dict[str, float]:
        """Return the five values and the RK4 sub-step, by MuscleParams field names.

        The sub-step is PATH_MUSCLE_H_MAX_S; the names are those of
        fes_sim.muscle's MuscleParams.
        """
        return {'f_m': self.f_m, 'k_m': self.k_m, 'k_s': self.k_s, 'l_c0': self.l_c0,
                'l0': self.l0, 'h_max_s': PATH_MUSCLE_H_MAX_S}


def demar_parameters(props: ScaledProperties) -> DemarParameters:
    """Return the DEMAR parameters of a muscle from its scaled human properties (the rule).

    f_m = F_max (N): the model's maximal force is the muscle's maximal
    isometric force. l_c0 = optimal fibre length (m): the contractile
    element's rest length (the seed's 8.2 cm quadriceps / 10.7 cm hamstrings
    are of the order of the source's vasti 8.4 cm and biceps femoris long
    head 10.9 cm). l0 = the muscle-tendon length with the fibres at their
    optimal length and the tendon slack, l_opt cos(pennation) + l_ts (m;
    Zajac 1989): where eps = 0 and, relaxed, eps_c = 0, the peak of the
    force-length curve (eq. 2). k_s, the series element, is the tendon's
    stiffness: it stretches by TENDON_STRAIN_AT_F_MAX (3.3 %) of l_ts at
    f_m, k_s = f_m / (0.033 l_ts) (Zajac 1989). k_m keeps the seed
    quadriceps' dimensionless ratio k_m l_c0 / f_m = 1e4 * 0.082 / 500 = 1.64,
    so it scales with the force and inversely with the fibre length. For
    every muscle of the lower-limb file k_s l_c0 > f_m (the seed's 1.64), so
    the denominator of the seed's eq. 4, (k_s + k_c) l_c0 - S F_c, stays
    positive up to F_c = f_m as it does for the seed.
    """
    f_m = props.max_isometric_force_n
    l_c0 = props.optimal_fibre_length_m
    k_m = SEED_K_M_N_PER_M * (f_m / SEED_F_M_N) * (SEED_L_C0_M / l_c0)
    k_s = f_m / (TENDON_STRAIN_AT_F_MAX * props.tendon_slack_length_m)
    return DemarParameters(props.name, f_m, k_m, k_s, l_c0, props.optimal_length_m)


def default_parameters(geometry: PathGeometry) -> tuple[DemarParameters, ...]:
    """Return the DEMAR parameters of every muscle of ``geometry`` (muscle_names order).

    The rule of :func:`demar_parameters`.
    """
    return tuple(demar_parameters(p) for p in geometry.scaled_properties())
