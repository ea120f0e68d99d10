"""The load on the crank: an ergometer, a trike on flat ground, or an isokinetic motor.

Every free-wheeling load is one law on the crank (chosen at set-up, the
same compiled arithmetic for all):

    I_load dtheta^2/dt^2 (added to the legs' projected inertia),
    tau_load(omega) = -T0 tanh(omega / OMEGA_SMOOTH) - b omega - c2 omega |omega|   (N m)

- ``ergometer``: a flywheel of inertia I_load at the crank, a constant
  resistive torque T0 (a brake) and a viscous torque b omega;
- ``trike`` on flat ground (opty's one-legged time trial, csu-hmc/opty
  ``examples-gallery/advanced/plot_one_legged_time_trial.py``): rider and
  trike of mass m on wheels of radius r_w driven through the gear ratio G
  (wheel speed G omega): I_load = (2 J + m r_w^2) G^2, rolling T0 = C_r m g
  r_w G, air drag c2 = 1/2 rho C_D A G^3 r_w^3; b = 0;
- ``isokinetic``: a motor holds the crank at a set cadence whatever the
  muscles do; the muscles' power is measured and the motor's torque
  reported (ergometer studies at 60 rpm: Szecsi, Straube & Fornusek 2014).

The constant torque resists motion in either direction; tanh with
OMEGA_SMOOTH keeps it smooth through omega = 0 (a stalled crank is not
held by a discontinuous friction). The distance a ride covers is r_w G per
radian of crank on the trike; on an ergometer and the isokinetic motor it
is ``distance_per_turn_m`` per turn.
"""

from dataclasses import dataclass
import enum
import math
from typing import Any, Mapping

import numpy as np

from fes_sim.keys import typed_block

GRAVITY_M_S2 = 9.81        # m/s^2, as the body's (fes_sim.body.dynamics.GRAVITY_M_S2)
# Crank speed below which the constant resistive torque fades to 0 (rad/s) [chosen: 0.05
# rad/s = 0.5 rpm, far below any riding cadence].
OMEGA_SMOOTH_RAD_S = 0.05

# The trike of opty's one-legged time trial (csu-hmc/opty, plot_one_legged_time_trial.py):
# A_r 0.55 m^2, C_D 1.15, C_r 0.006 (Wilson 2004, Bicycling Science, Tab 5.1, upright
# commuting bike), G 2, J 0.1524 kg m^2 (rear wheel), m 85 kg, rho 1.204 kg/m^3, r_w 0.3 m.
TRIKE_DEFAULTS = {'mass_kg': 85.0, 'wheel_radius_m': 0.3, 'gear_ratio': 2.0,
                  'wheel_inertia_kg_m2': 0.1524, 'rolling_coefficient': 0.006,
                  'drag_coefficient': 1.15, 'frontal_area_m2': 0.55,
                  'air_density_kg_m3': 1.204}
# A leg ergometer at the crank [chosen by us, no published device: a flywheel of 1 kg m^2,
# 1 N m brake and 0.1 N m s/rad, about 8 W at 50 rpm, near the power of FES cycling in
# complete SCI (8-35 W, Szecsi et al. 2014)].
ERGOMETER_DEFAULTS = {'flywheel_inertia_kg_m2': 1.0, 'resistive_torque_n_m': 1.0,
                      'viscous_n_m_s_per_rad': 0.1}
# Distance per crank turn on an ergometer (m): the EMA team's trike's count, 1.5 wheel turns
# of a 0.66 m (26 inch) wheel per crank turn (lara-unb/ema_fes_cycling control_node.py).
EMA_DISTANCE_PER_TURN_M = 1.5 * math.pi * 0.66
ISOKINETIC_DEFAULT_RPM = 60.0    # rpm [Szecsi, Straube & Fornusek 2014]

_KEYS = {
    'ergometer': {'type', 'distance_per_turn_m', *ERGOMETER_DEFAULTS},
    'trike': {'type', *TRIKE_DEFAULTS},
    'isokinetic': {'type', 'cadence_rpm', 'distance_per_turn_m'},
}


class LoadKind(enum.Enum):
    """What drives or resists the crank."""

    ERGOMETER = 'ergometer'
    TRIKE = 'trike'
    ISOKINETIC = 'isokinetic'


@dataclass(frozen=True)
class CrankLoad:
    """The load law of the module docstring, in SI units.

    inertia_kg_m2 (I_load at the crank), constant_n_m (T0), viscous_n_m_s
    (b, N m s/rad), quadratic_n_m_s2 (c2, N m s^2/rad^2),
    distance_per_rad_m (m of travel per rad of crank), isokinetic_rad_s
    (the motor's crank speed; isokinetic only), and the mapping it was read
    from (``settings``).
    """

    kind: LoadKind = LoadKind.ERGOMETER
    inertia_kg_m2: float = ERGOMETER_DEFAULTS['flywheel_inertia_kg_m2']
    constant_n_m: float = ERGOMETER_DEFAULTS['resistive_torque_n_m']
    viscous_n_m_s: float = ERGOMETER_DEFAULTS['viscous_n_m_s_per_rad']
    quadratic_n_m_s2: float = 0.0
    distance_per_rad_m: float = EMA_DISTANCE_PER_TURN_M / (2.0 * math.pi)
    isokinetic_rad_s: float = 0.0
    settings: tuple[tuple[str, float], ...] = ()

    @property
    def isokinetic(self) -> bool:
        """Whether a motor prescribes the crank's motion."""
        return self.kind == LoadKind.ISOKINETIC

    def torque(self, omega_rad_s: float) -> float:
        """tau_load (N m) at crank speed omega (rad/s): :func:`load_torque`."""
        return load_torque(omega_rad_s, self.constant_n_m, self.viscous_n_m_s,
                           self.quadratic_n_m_s2)

    def as_array(self) -> np.ndarray:
        """(I_load, T0, b, c2, OMEGA_SMOOTH) as the compiled ride takes them."""
        return np.array([self.inertia_kg_m2, self.constant_n_m, self.viscous_n_m_s,
                         self.quadratic_n_m_s2, OMEGA_SMOOTH_RAD_S])

    def describe(self) -> dict[str, Any]:
        """Return the load as its scenario keys, for reports."""
        return {'type': self.kind.value, **dict(self.settings)}


def load_torque(omega: float, constant: float, viscous: float, quadratic: float) -> float:
    """tau_load = -T0 tanh(omega / OMEGA_SMOOTH) - b omega - c2 omega |omega| (N m)."""
    return (-constant * math.tanh(omega / OMEGA_SMOOTH_RAD_S) - viscous * omega
            - quadratic * omega * abs(omega))


def _value(block: Mapping[str, Any], key: str, default: float, where: str,
           positive: bool = False) -> float:
    value = block.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value) or value < 0.0 or (positive and value == 0.0):
        raise ValueError(f'{where}.{key}: must be a finite number '
                         f'{"> 0" if positive else ">= 0"}, got {value!r}')
    return float(value)


def load_from_mapping(block: Any, where: str = 'cycling.load') -> CrankLoad:
    """Validate a ``load:`` mapping (``type`` and its keys); ValueError names the bad key."""
    kind = typed_block(where, block, _KEYS, 'load')
    per_turn = _value(block, 'distance_per_turn_m', EMA_DISTANCE_PER_TURN_M, where)
    if kind == 'ergometer':
        v = {k: _value(block, k, d, where, positive=(k == 'flywheel_inertia_kg_m2'))
             for k, d in ERGOMETER_DEFAULTS.items()}
        return CrankLoad(LoadKind.ERGOMETER, v['flywheel_inertia_kg_m2'],
                         v['resistive_torque_n_m'], v['viscous_n_m_s_per_rad'], 0.0,
                         per_turn / (2.0 * math.pi), 0.0,
                         tuple(sorted({**v, 'distance_per_turn_m': per_turn}.items())))
    if kind == 'trike':
        v = {k: _value(block, k, d, where, positive=k in ('mass_kg', 'wheel_radius_m',
                                                          'gear_ratio'))
             for k, d in TRIKE_DEFAULTS.items()}
        g, r, m = v['gear_ratio'], v['wheel_radius_m'], v['mass_kg']
        return CrankLoad(
            LoadKind.TRIKE, (2.0 * v['wheel_inertia_kg_m2'] + m * r * r) * g * g,
            v['rolling_coefficient'] * m * GRAVITY_M_S2 * r * g, 0.0,
            0.5 * v['air_density_kg_m3'] * v['drag_coefficient'] * v['frontal_area_m2']
            * g ** 3 * r ** 3, r * g, 0.0, tuple(sorted(v.items())))
    rpm = _value(block, 'cadence_rpm', ISOKINETIC_DEFAULT_RPM, where, positive=True)
    return CrankLoad(LoadKind.ISOKINETIC, 0.0, 0.0, 0.0, 0.0, per_turn / (2.0 * math.pi),
                     rpm * 2.0 * math.pi / 60.0,
                     (('cadence_rpm', rpm), ('distance_per_turn_m', per_turn)))
