"""A ride's set-up as scenario keys: crank geometry, the load on the crank, the start.

Conventions (stated once; docs/cycling.md). The crank angle theta (rad) is
that of the right crank arm: theta = 0 when it points at the right hip
centre (the right pedal nearest the hip, the right knee most flexed),
positive in the pedalling direction (the pedal moves forward at the top
of the circle: clockwise seen from the rider's right, a positive rotation
about the pelvis y axis, the knee's axis). The left pedal is at theta +
pi. The right leg pushes the pedal away from the hip for theta in (0, pi),
the left leg for theta in (pi, 2 pi).

Geometry keys (``cycling:`` in a scenario), with units in their names:

- ``setup``: a preset of the keys below: ``recumbent_trike`` (default)
  or ``upright_ergometer`` (PRESETS); any key given overrides the preset.
- ``crank_length_m`` (0.15-0.175 m: CRANK_LENGTH_RANGE_M).
- ``crank_centre_m``: the crank centre's position relative to the pelvis
  origin (the midpoint of the hip joint centres), [forward, up] in the
  world (ground) frame (m).
- ``recline_deg``: the pelvis pitched back from upright by this angle (deg;
  0 = sitting upright): gravity turns in the pelvis frame, in which the
  body is modelled.
- ``ankle_angle_deg``: the ankles held at this dorsiflexion (deg).
- ``pedal_offset_m``: the pedal point in the foot frame, [forward, up] of
  the ankle joint centre (m).
- ``start_angle_deg``, ``start_cadence_rpm``: the crank at t = 0 (a
  motor or a helper starts the crank, as on real trikes).
- ``load``: :mod:`fes_sim.body.cycling.load`.

A geometry the legs cannot reach is refused before the run
(:func:`fes_sim.body.cycling.crank.check_reach`), naming the key.
"""

from dataclasses import dataclass, field, fields, replace
import math
from typing import Any, Mapping

from fes_sim.body.cycling.load import CrankLoad, load_from_mapping
from fes_sim.keys import refuse_unknown

_DEG = math.pi / 180.0

# Crank arm lengths of adult cranks (m) [ISO 4210 bicycles and FES trikes commonly fit
# 150-175 mm cranks; de Sousa et al. 2019's model: 0.153 m; opty's time trial: 0.175 m].
CRANK_LENGTH_RANGE_M = (0.15, 0.175)

# de Sousa, Shimabuko & Bo 2019 (anacsousa1/opensim-fes-cycling-control,
# Model/FESCyclingModel.osim): pelvis_tilt 0.7854 rad (45 deg reclined), pelvis_tx -0.7 m,
# pelvis_ty 0.05 m from the crank centre (the gear's pin joint at the ground origin), crank
# radius 0.153 m (the pedals' pin joints), ankles locked at 0. Their pelvis origin is not
# ours: their hip centre sits at (-0.0707, -0.0661) m in their pelvis frame (gait2392's
# hip_r), which their 45 deg tilt turns to (-0.0033, -0.0967) m in the ground frame; the
# crank centre is therefore 0.7033 m in front of and 0.0467 m above the hip centres, our
# pelvis origin. Their foot rests on a foot support at (0.12185, -0.02204) m in the
# calcaneus frame, which gait2392's subtalar offset (-0.04877, -0.04195) m puts at
# (0.0731, -0.0640) m from the ankle centre: our pedal offset.
DE_SOUSA_PEDAL_OFFSET_M = (0.0731, -0.0640)
PRESETS: Mapping[str, Mapping[str, Any]] = {
    'recumbent_trike': {
        'crank_length_m': 0.153, 'crank_centre_m': (0.7033, 0.0467), 'recline_deg': 45.0,
        'ankle_angle_deg': 0.0, 'pedal_offset_m': DE_SOUSA_PEDAL_OFFSET_M},
    # A rider sitting upright (a wheelchair) in front of a stationary leg ergometer
    # [chosen by us, no published set-up: the crank centre 0.60 m in front of and 0.35 m
    # below the hip centres puts the default subject's knee between 56 and 117 deg and the
    # hip flexion between 83 and 127 deg over a turn; crank length and pedal offset as the
    # trike's].
    'upright_ergometer': {
        'crank_length_m': 0.153, 'crank_centre_m': (0.60, -0.35), 'recline_deg': 0.0,
        'ankle_angle_deg': 0.0, 'pedal_offset_m': DE_SOUSA_PEDAL_OFFSET_M},
}
DEFAULT_SETUP = 'recumbent_trike'
# Start of a ride [chosen: the right crank at the hip, 50 rpm, about the cadence the
# EMA team's riders pedal at (lara-unb/ema_fes_cycling)].
DEFAULT_START_ANGLE_DEG = 0.0
DEFAULT_START_CADENCE_RPM = 50.0


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value):
        raise ValueError(f'{where}: must be a finite number, got {value!r}')
    return float(value)


def _pair(where: str, value: Any) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ValueError(f'{where}: must be a pair [forward, up] of numbers (m), got {value!r}')
    return _number(f'{where}[0]', value[0]), _number(f'{where}[1]', value[1])


@dataclass(frozen=True)
class CyclingConfig:
    """A ride's geometry, load and start (module docstring); SI units inside.

    crank_length_m, crank_centre_m (forward, up; world frame, m), recline_rad,
    ankle_rad (dorsiflexion), pedal_offset_m (forward, up; foot frame, m),
    start_angle_rad, start_cadence_rad_s, load.
    """

    setup: str = DEFAULT_SETUP
    crank_length_m: float = 0.153
    crank_centre_m: tuple[float, float] = (0.7033, 0.0467)
    recline_rad: float = 45.0 * _DEG
    ankle_rad: float = 0.0
    pedal_offset_m: tuple[float, float] = DE_SOUSA_PEDAL_OFFSET_M
    start_angle_rad: float = DEFAULT_START_ANGLE_DEG * _DEG
    start_cadence_rad_s: float = DEFAULT_START_CADENCE_RPM * 2.0 * math.pi / 60.0
    load: CrankLoad = field(default_factory=CrankLoad)

    @property
    def crank_centre_pelvis_m(self) -> tuple[float, float]:
        """Return the crank centre in the pelvis frame (x, z) (m): the world offset, reclined."""
        fx, up = self.crank_centre_m
        c, s = math.cos(self.recline_rad), math.sin(self.recline_rad)
        # The pelvis frame is the world turned back by the recline: R(-recline) (forward, up).
        return c * fx + s * up, -s * fx + c * up

    def gravity_pelvis(self, g_m_s2: float) -> tuple[float, float]:
        """Gravity (x, z) in the pelvis frame (m/s^2): backwards and down when reclined."""
        return -g_m_s2 * math.sin(self.recline_rad), -g_m_s2 * math.cos(self.recline_rad)

    def describe(self) -> dict[str, Any]:
        """Return the keys as a scenario writes them (degrees, rpm), for reports."""
        return {'setup': self.setup, 'crank_length_m': self.crank_length_m,
                'crank_centre_m': list(self.crank_centre_m),
                'recline_deg': self.recline_rad / _DEG, 'ankle_angle_deg': self.ankle_rad / _DEG,
                'pedal_offset_m': list(self.pedal_offset_m),
                'start_angle_deg': self.start_angle_rad / _DEG,
                'start_cadence_rpm': self.start_cadence_rad_s * 60.0 / (2.0 * math.pi),
                'load': self.load.describe()}


KEYS = ('setup', 'crank_length_m', 'crank_centre_m', 'recline_deg', 'ankle_angle_deg',
        'pedal_offset_m', 'start_angle_deg', 'start_cadence_rpm', 'load')


def from_mapping(data: Any, where: str = 'cycling') -> CyclingConfig:
    """Validate a ``cycling:`` mapping; ValueError names the bad key (``cycling.<key>``)."""
    if not isinstance(data, Mapping):
        raise ValueError(f'{where}: must be a mapping of ride keys, got {data!r}')
    refuse_unknown(where, data, KEYS)
    setup = data.get('setup', DEFAULT_SETUP)
    if setup not in PRESETS:
        raise ValueError(f'{where}.setup: must be one of {sorted(PRESETS)}, got {setup!r}')
    values = {**PRESETS[setup], **{k: v for k, v in data.items() if k not in ('setup', 'load')}}
    crank = _number(f'{where}.crank_length_m', values['crank_length_m'])
    lo, hi = CRANK_LENGTH_RANGE_M
    if not lo - 1e-12 <= crank <= hi + 1e-12:
        raise ValueError(f'{where}.crank_length_m: must be within {lo}-{hi} m, got {crank!r}')
    recline = _number(f'{where}.recline_deg', values['recline_deg'])
    if not -30.0 <= recline <= 80.0:
        raise ValueError(f'{where}.recline_deg: must be within -30 and 80 deg, '
                         f'got {recline!r}')
    ankle = _number(f'{where}.ankle_angle_deg', values['ankle_angle_deg'])
    if not -50.0 <= ankle <= 20.0:
        raise ValueError(f"{where}.ankle_angle_deg: must be within the ankle's range, -50 to "
                         f'20 deg (dorsiflexion positive), got {ankle!r}')
    cadence = _number(f'{where}.start_cadence_rpm',
                      data.get('start_cadence_rpm', DEFAULT_START_CADENCE_RPM))
    if cadence < 0.0:
        raise ValueError(f'{where}.start_cadence_rpm: must be >= 0 rpm (the pedalling '
                         f'direction), got {cadence!r}')
    load = load_from_mapping(data.get('load', {'type': 'ergometer'}), f'{where}.load')
    return CyclingConfig(
        setup=setup, crank_length_m=crank,
        crank_centre_m=_pair(f'{where}.crank_centre_m', values['crank_centre_m']),
        recline_rad=recline * _DEG, ankle_rad=ankle * _DEG,
        pedal_offset_m=_pair(f'{where}.pedal_offset_m', values['pedal_offset_m']),
        start_angle_rad=_number(f'{where}.start_angle_deg',
                                data.get('start_angle_deg', DEFAULT_START_ANGLE_DEG)) * _DEG,
        start_cadence_rad_s=cadence * 2.0 * math.pi / 60.0, load=load)


def with_load(config: CyclingConfig, load: CrankLoad) -> CyclingConfig:
    """Return ``config`` with another load."""
    return replace(config, load=load)


FIELD_NAMES = tuple(f.name for f in fields(CyclingConfig))
