"""Passive joint moments (N m) of the body model: damping, knee ligaments, Riener-Edrich, seat.

And the force (N) of a standing frame's stop under a vertical pelvis
(:func:`frame_stop_force`).

Sign convention: a moment is positive in the joint's positive direction
(:mod:`fes_sim.body.urdf`), so at the knee positive = flexion moment. Angles
are in rad. The scalar functions are compiled with numba so the body's
compiled step can call them; they also work from Python on floats.
"""

from dataclasses import dataclass, fields
import math
from typing import Any, Mapping

from numba import njit

from fes_sim.keys import refuse_unknown

# Default joint viscosity (N m s/rad) [calibrated]: linear damping b = 2 I delta / T
# that reproduces the amplitude decay of a published Wartenberg pendulum trace
# (docs/validation.md; flexion peaks 0.94, 0.60, 0.38, 0.26 rad: mean logarithmic decrement
# per period delta = ln(0.94 / 0.26) / 3 = 0.428) with the default subject's
# shank+foot about the knee (I = 0.370 kg m^2, small-amplitude period T = 1.18 s,
# fes_sim.body.dynamics.knee_pendulum): b = 2 * 0.370 * 0.428 / 1.18 = 0.27.
# It lies inside the 0.1-0.8 N m s/rad range usually quoted for the knee [unconfirmed].
DEFAULT_DAMPING_N_M_S_PER_RAD = 0.27

# Riener & Edrich 1999 exponent of the last (extension-limiting) term, per degree
# of knee flexion: 1.50 in gurchiek/nms-dyn rienerEdrich1999PassiveKneeMoment.m
# [confirmed there]; the paper may print 0.150 [unconfirmed which]. With 1.50 the
# term is exp(2.22) = 9.2 N m at full extension and < 0.01 N m beyond 5 deg of
# flexion; with 0.150 it still gives 0.46 N m at 20 deg.
RIENER_EDRICH_C_PER_DEG = 1.50

# Seat under the thighs (seated posture): a one-sided spring-damper on each free hip
# flexion that holds the thigh at its seated angle [chosen by us: the default subject's
# leg (thigh, shank and foot, posture seated) weighs 35.5 N m about the hip, which sinks
# it into the seat by 1.0 deg; the damping is 0.86 of critical for that leg (inertia
# about the hip 1.68 kg m^2); both from Pinocchio on the Human 36 body].
SEAT_STIFFNESS_N_M_PER_RAD = 2000.0
SEAT_DAMPING_N_M_S_PER_RAD = 100.0

# The stop of a standing frame under a pelvis that slides vertically
# (fes_sim.body.dynamics.BodyConfig.frame_stop_m): a one-sided spring-damper on the
# pelvis height [chosen by us: a padded stop that carries the whole default subject,
# 73 kg, 716 N, at 14 mm, with 0.52 of critical damping, 2 sqrt(k m) = 3.8e3 N s/m;
# its period, 0.24 s, needs no sub-step at 1 ms].
FRAME_STOP_STIFFNESS_N_PER_M = 5e4
FRAME_STOP_DAMPING_N_S_PER_M = 2e3

_RAD_TO_DEG = 180.0 / math.pi


@njit(cache=True, nogil=True)
def andersen_knee_ligament_moment(knee_flexion_rad: float) -> float:
    """Knee ligament limit moment (N m, flexion positive), Andersen 1999.

    M = 6.09 exp(-33.94 (q + 0.13)) - 11.03 exp(-11.33 (2.40 - q)), q = knee
    flexion (rad) [Andersen 1999 thesis table G.2 / eq. 4.4, as coded in
    antoinefalisse/3dpredictsim PassiveMomentsData.m, confirmed there]. It resists
    hyperextension (q < 0) and deep flexion (q > 2.4).
    """
    q = knee_flexion_rad
    return 6.09 * math.exp(-33.94 * (q + 0.13)) - 11.03 * math.exp(-11.33 * (2.40 - q))


@njit(cache=True, nogil=True)
def seat_moment(hip_flexion_rad: float, hip_velocity_rad_s: float, seat_rad: float) -> float:
    """Support moment of the seat on the hip (N m, flexion positive).

    While the thigh is below the seat (hip flexion under ``seat_rad``, the
    seated angle), k (seat - q) - c v with SEAT_STIFFNESS_N_M_PER_RAD and
    SEAT_DAMPING_N_M_S_PER_RAD, clamped at 0: the seat pushes the thigh up and
    never holds it down, so the leg lifts off freely.
    """
    depth = seat_rad - hip_flexion_rad
    if depth <= 0.0:
        return 0.0
    return max(0.0, SEAT_STIFFNESS_N_M_PER_RAD * depth
               - SEAT_DAMPING_N_M_S_PER_RAD * hip_velocity_rad_s)


@njit(cache=True, nogil=True)
def frame_stop_force(height_m: float, velocity_m_s: float, stop_height_m: float,
                     stiffness_n_per_m: float = FRAME_STOP_STIFFNESS_N_PER_M,
                     damping_n_s_per_m: float = FRAME_STOP_DAMPING_N_S_PER_M) -> float:
    """Upward force (N) of a standing frame's stop on a pelvis at ``height_m`` (m).

    Below ``stop_height_m``, k (stop - z) - c z' (z' in m/s), clamped at 0: the
    stop pushes the pelvis up and never holds it down.
    """
    depth = stop_height_m - height_m
    if depth <= 0.0:
        return 0.0
    return max(0.0, stiffness_n_per_m * depth - damping_n_s_per_m * velocity_m_s)


@njit(cache=True, nogil=True)
def riener_edrich_knee_moment(hip_flexion_rad: float, knee_flexion_rad: float,
                              ankle_dorsiflexion_rad: float,
                              c_per_deg: float = RIENER_EDRICH_C_PER_DEG) -> float:
    """Passive knee moment of all passive structures (N m, flexion positive).

    Riener & Edrich 1999, angles in degrees inside: hip flexion ph, knee
    flexion pk, ankle dorsiflexion pa (the sign convention of gurchiek/nms-dyn,
    which flipped the paper's ankle sign so that dorsiflexion is positive):
    M = exp(1.800 + 0.0460 pa - 0.0352 pk + 0.0217 ph)
        - exp(-3.971 + 0.0004 pa + 0.0495 pk - 0.0128 ph) - 4.820 + exp(2.220 - c pk).
    ``c_per_deg``: see RIENER_EDRICH_C_PER_DEG for the 1.50 / 0.150 ambiguity.
    """
    ph = hip_flexion_rad * _RAD_TO_DEG
    pk = knee_flexion_rad * _RAD_TO_DEG
    pa = ankle_dorsiflexion_rad * _RAD_TO_DEG
    return (math.exp(1.800 + 0.0460 * pa - 0.0352 * pk + 0.0217 * ph)
            - math.exp(-3.971 + 0.0004 * pa + 0.0495 * pk - 0.0128 * ph)
            - 4.820 + math.exp(2.220 - c_per_deg * pk))


@dataclass(frozen=True)
class PassiveConfig:
    """Which passive moments act on the free joints, and their constants.

    damping_n_m_s_per_rad: viscous moment -b v on every free joint (0 = off).
    knee_ligament: Andersen 1999 limit moment on each free knee.
    knee_ligament_scale: a factor (1) on that moment: 1 as published, another
    value a subject's own (``fes-sim identify``'s pendulum fit of damping and
    ligament gives one).
    riener_edrich: Riener & Edrich 1999 passive knee moment on each free knee
    (default off: it is a whole-joint fit that already contains the ligaments
    and, in the seated posture, pulls the shank 3.5 N m towards extension).
    riener_edrich_c_per_deg: its last exponent (1/deg).
    seat: a seat under the thighs (posture seated only): :func:`seat_moment` on
    each free hip flexion, at the hip's starting angle (default off).
    """

    damping_n_m_s_per_rad: float = DEFAULT_DAMPING_N_M_S_PER_RAD
    knee_ligament: bool = True
    knee_ligament_scale: float = 1.0
    riener_edrich: bool = False
    riener_edrich_c_per_deg: float = RIENER_EDRICH_C_PER_DEG
    seat: bool = False

    @classmethod
    def off(cls) -> 'PassiveConfig':
        """No passive moment at all (conservative body, for energy tests)."""
        return cls(damping_n_m_s_per_rad=0.0, knee_ligament=False, riener_edrich=False)

    def validated(self) -> 'PassiveConfig':
        """Return self, or raise ValueError naming the bad field."""
        for name in ('damping_n_m_s_per_rad', 'riener_edrich_c_per_deg', 'knee_ligament_scale'):
            value = getattr(self, name)
            if (isinstance(value, bool) or not isinstance(value, (int, float))
                    or not math.isfinite(value) or value < 0.0):
                raise ValueError(f'passive.{name} must be a finite number >= 0, got {value!r}')
        for name in ('knee_ligament', 'riener_edrich', 'seat'):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f'passive.{name} must be true or false, '
                                 f'got {getattr(self, name)!r}')
        return self

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> 'PassiveConfig':
        """Build a PassiveConfig from a configuration mapping (ValueError names unknown keys)."""
        if not isinstance(data, Mapping):
            raise ValueError(f'passive must be a mapping, got {data!r}')
        refuse_unknown('passive', data, [f.name for f in fields(cls)])
        return cls(**dict(data)).validated()
