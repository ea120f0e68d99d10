"""The model against published validation targets (sources in docs/validation.md).

:func:`checks` gives the figures whose table (:func:`format_table`) ``fes-sim
validate`` prints (:mod:`fes_sim.cli.validate`) and docs/validation.md
quotes, each with whether it is within its target band:

* pendulum (Wartenberg) test, seated, released 1.06 rad from rest as in the
  published trace: flexion peaks (0.94, 0.60, 0.38, 0.26 rad from rest) and
  the first periods (1.10, 1.10, 1.09 s), each met within TRACE_TOLERANCE;
* isometric knee torque of a fused quadriceps tetanus at full recruitment
  (20-60 N m in paraplegic subjects, unconfirmed), knee straight;
* the muscle calibration figures (docs/calibration.md);
* the lower limb (config/lower_limb.yaml, docs/lower_limb.md): moment arms
  of the vasti, hamstrings, gastrocnemius and tibialis anterior against
  published values and against the source model's own curves (gait2392,
  :func:`source_model_checks`), the knee-extension torque-angle peak, and
  the gastrocnemius's dependence on the knee (:func:`lower_limb_checks`);
* fatigue, Bickel et al. 2004's protocol (six pulses 70 ms apart, one train
  per second, 180 trains, quadriceps isometric): the last train's peak force
  44-67 % below the first's for every family with fatigue, below 2 % without;
* FES cycling (docs/cycling.md): the isokinetic ride at 60 rpm
  (config/cycling_isokinetic.yaml), the muscles' mean power against 8-35 W
  and the knee extensors' share of the positive work (most of it; 83 %
  reported), Szecsi, Straube & Fornusek 2014; the trike's cadence
  (config/cycling.yaml, calibrated to 50 rpm) against the 35-60 rpm of a
  steady ride; the power a 6 min isokinetic ride with fatigue loses
  (config/cycling_fatigue.yaml) against 20-50 % (:func:`cycling_checks`).
"""

import copy
from dataclasses import dataclass

import numpy as np

from fes_sim import scenario
from fes_sim.files import config_dir
from fes_sim.muscle.calibration import bickel_decline, command_metrics
from fes_sim.muscle.models import FAMILY_NAMES, model_params
from fes_sim.muscle.params import muscle_params, Variant
from fes_sim.sim import engine

PENDULUM_RELEASE_FROM_REST_RAD = 1.06
PENDULUM_PEAKS_RAD = (0.94, 0.60, 0.38, 0.26)
PENDULUM_PERIODS_S = (1.10, 1.10, 1.09)
# A traced value (one subject, one trace) is met within this fraction of it.
TRACE_TOLERANCE = 0.1
# Peak force decline over Bickel 2004's 180 trains (%): 44 % able-bodied, 56-67 % SCI
# quadriceps [Bickel et al. 2004]; without fatigue the model must stay within 2 %.
BICKEL_DECLINE_PCT = (44.0, 67.0)
NO_FATIGUE_DECLINE_PCT = 2.0


def pendulum_figures() -> dict[str, list[float]]:
    """Flexion peaks (rad from rest) and periods (s) of the shipped pendulum scenario."""
    data = scenario.read_yaml(config_dir() / 'pendulum.yaml')
    probe = engine.Engine(scenario.from_mapping(data))
    rest = probe.body.pendulum_parameters('right_knee')
    q_rest = float(rest.equilibrium_rad)
    data = copy.deepcopy(data)
    data['body']['joint_angles_rad'] = {'right_knee': q_rest - PENDULUM_RELEASE_FROM_REST_RAD}
    result = engine.run(scenario.from_mapping(data))
    q = result.joint('right_knee') - q_rest
    v = result.velocity[:, result.joint_names.index('right_knee')]
    turns = np.flatnonzero(np.diff(np.sign(v)) != 0) + 1
    peaks = turns[q[turns] > 0.0]
    return {'rest_rad': [q_rest], 'peaks_rad': [float(x) for x in q[peaks][:4]],
            'periods_s': [float(x) for x in np.diff(result.t[peaks])[:3]]}


def isometric_torque() -> float:
    """Peak extension torque (N m) of a 1 s fused (50 Hz) quadriceps train, knee held straight."""
    result = engine.run(scenario.load(config_dir() / 'isometric.yaml'))
    window = (result.t > 2.3) & (result.t < 3.3)
    return float(-result.torque('right_knee')[window].min())


@dataclass(frozen=True)
class Check:
    """One validation figure: the model's values against a target band for each.

    bands: (low, high) per value, in ``unit``; ``target`` says how the band
    was set (a published range, or a tolerance about a traced value).
    """

    name: str
    values: tuple[float, ...]
    bands: tuple[tuple[float, float], ...]
    unit: str
    target: str
    digits: int = 2

    @property
    def within(self) -> bool:
        """Whether every value lies in its band (ends included)."""
        return all(low <= v <= high for v, (low, high) in zip(self.values, self.bands))

    @property
    def verdict(self) -> str:
        """'within' or 'OUTSIDE' the target band: the last column of the table."""
        return 'within' if self.within else 'OUTSIDE'

    def shown(self) -> str:
        """Return the model's values as printed."""
        # round(...) + 0.0: a value that rounds to zero prints 0, never -0.
        return ', '.join(f'{round(v, self.digits) + 0.0:.{self.digits}f}'
                         for v in self.values) + \
            (f' {self.unit}' if self.unit else '')


def around(values: 'tuple[float, ...]', fraction: float) -> tuple[tuple[float, float], ...]:
    """Bands of +-``fraction`` (relative) about each of ``values``."""
    return tuple((v * (1.0 - fraction), v * (1.0 + fraction)) for v in values)


def checks() -> list[Check]:
    """Every validation figure of the shipped scenarios beside its target band."""
    pend = pendulum_figures()
    tolerance = TRACE_TOLERANCE
    found = [
        Check('pendulum: flexion peaks (from rest)', tuple(pend['peaks_rad']),
              around(PENDULUM_PEAKS_RAD, tolerance), 'rad',
              ', '.join(f'{x:.2f}' for x in PENDULUM_PEAKS_RAD) + f' +-{tolerance:.0%}'),
        Check('pendulum: first periods', tuple(pend['periods_s']),
              around(PENDULUM_PERIODS_S, tolerance), 's',
              ', '.join(f'{x:.2f}' for x in PENDULUM_PERIODS_S) + f' +-{tolerance:.0%}',
              digits=3),
        Check('isometric knee torque, 50 Hz quadriceps',
              (isometric_torque(),), ((20.0, 60.0),), 'N m', '20-60 N m (unconfirmed)',
              digits=1)]
    for variant in Variant:
        m = command_metrics(muscle_params('quadriceps', variant))
        label = variant.name.lower()
        found += [
            Check(f'muscle ({label}): twitch / tetanus', (m['twitch_ratio'],), ((0.1, 0.2),),
                  '', '0.1-0.2', digits=3),
            Check(f'muscle ({label}): fusion frequency', (m['fusion_hz'],), ((20.0, 30.0),),
                  'Hz', '20-30 Hz', digits=1),
            Check(f'muscle ({label}): rise time 10-90 %', (m['rise_s'] * 1e3,),
                  ((80.0, 120.0),), 'ms', '80-120 ms', digits=0)]
    found += fatigue_checks()
    found += lower_limb_checks()
    found += cycling_checks()
    return found


# FES cycling of complete SCI at 60 rpm on an isokinetic ergometer: mean power 8-35 W, the
# knee extensors doing most of the positive work (83 % in 12 of 16 subjects) [Szecsi,
# Straube & Fornusek 2014, J NeuroEng Rehabil 11:123]. A steady trike ride: 35-60 rpm (the
# EMA team's riders, about 50 rpm).
CYCLING_POWER_W = (8.0, 35.0)
CYCLING_KNEE_EXTENSOR_SHARE = (0.5, 1.0)
CYCLING_CADENCE_RPM = (35.0, 60.0)
# Power lost over a 6 min isokinetic ride with fatigue (%): 20-50 % [issue band; Haapala
# et al. 2008, J NeuroEng Rehabil: knee power capacity down about 30 % within 4 min],
# the first 30 s against the last 30 s [chosen].
CYCLING_FATIGUE_LOSS_PCT = (20.0, 50.0)
CYCLING_FATIGUE_WINDOW_S = 30.0
# The means are over the last 20 s of the 60 s rides [chosen: past the start's transient].
CYCLING_MEAN_LAST_S = 20.0


def cycling_checks() -> list[Check]:
    """Return the rides' figures beside their bands (docs/cycling.md)."""
    iso = engine.run(scenario.load(config_dir() / 'cycling_isokinetic.yaml'))
    trike = engine.run(scenario.load(config_dir() / 'cycling.yaml'))
    tired = engine.run(scenario.load(config_dir() / 'cycling_fatigue.yaml'))
    rows = int(round(CYCLING_FATIGUE_WINDOW_S / tired.scenario.step_s))
    loss = 100.0 * (1.0 - np.mean(tired.power_w[-rows:]) / np.mean(tired.power_w[1:rows + 1]))
    return [
        Check('cycling: isokinetic 60 rpm, mean muscle power',
              (iso.mean_power_w(CYCLING_MEAN_LAST_S),), (CYCLING_POWER_W,), 'W',
              '8-35 W (Szecsi 2014)', digits=1),
        Check('cycling: knee extensors, share of positive work',
              (iso.positive_work_share(),), (CYCLING_KNEE_EXTENSOR_SHARE,), '',
              'most, 0.83 reported (Szecsi 2014)', digits=2),
        Check('cycling: trike cadence, last 20 s (calibrated to 50)',
              (trike.mean_cadence_rpm(CYCLING_MEAN_LAST_S),), (CYCLING_CADENCE_RPM,), 'rpm',
              '35-60 rpm (steady)', digits=1),
        Check('cycling: 6 min isokinetic with fatigue, power lost', (float(loss),),
              (CYCLING_FATIGUE_LOSS_PCT,), '%', '20-50 % (Haapala 2008: ~30 % in 4 min)',
              digits=1)]


def fatigue_checks() -> list[Check]:
    """Bickel 2004 decline of every family's quadriceps, with fatigue and without (%)."""
    low, high = BICKEL_DECLINE_PCT
    found = []
    for family in FAMILY_NAMES:
        for fatigue in (True, False):
            decline = 100.0 * bickel_decline(model_params(family, 'quadriceps', fatigue=fatigue))
            if fatigue:
                found.append(Check(f'fatigue ({family}): Bickel 2004 decline', (decline,),
                                   ((low, high),), '%',
                                   f'{low:.0f}-{high:.0f} % (Bickel 2004)', digits=1))
            else:
                found.append(Check(f'no fatigue ({family}): Bickel 2004 decline', (decline,),
                                   ((-NO_FATIGUE_DECLINE_PCT, NO_FATIGUE_DECLINE_PCT),), '%',
                                   f'< {NO_FATIGUE_DECLINE_PCT:.0f} %', digits=2))
    return found


# In vivo and cadaver moment arms vary between subjects: a published value is met
# within this fraction of it [chosen].
MOMENT_ARM_TOLERANCE = 0.2
# Knee-extension torque-angle curve (config/knee_extension.yaml): peak angle (deg) and
# peak extension torque (N m) bands, docs/lower_limb.md "Experiments".
KNEE_PEAK_ANGLE_DEG = (30.0, 75.0)
KNEE_PEAK_TORQUE_N_M = (40.0, 200.0)


def moment_arms_mm(muscle: str, joint: str, angles_deg: 'tuple[float, ...]',
                   sign: float = 1.0) -> tuple[float, ...]:
    """Return ``sign`` times the moment arm (mm) of ``muscle`` at ``joint`` per angle (deg).

    The default subject, standing posture, only ``joint`` turned.
    """
    import math

    from fes_sim.body.paths.geometry import PathGeometry
    from fes_sim.body.urdf import JOINT_NAMES
    geometry = PathGeometry.from_yaml()
    row, column = geometry.muscle_names.index(muscle), JOINT_NAMES.index(joint)
    out = []
    for angle in angles_deg:
        q = np.zeros(len(JOINT_NAMES))
        q[column] = math.radians(angle)
        out.append(sign * 1e3 * float(geometry.moment_arms(q)[row, column]))
    return tuple(out)


def lower_limb_figures() -> dict[str, float]:
    """Return the knee scan's peak and the plantar-flexion ratios of the lower limb.

    Peak angle (deg) and extension torque (N m) of the knee scan; the
    plantar-flexion torque ratios knee 90 deg / knee 0 deg of the
    gastrocnemius and the soleus.
    """
    import math

    from fes_sim.cli import scan
    data = scenario.read_yaml(config_dir() / 'knee_extension.yaml')
    curve = scan.scan(data, 'right_knee', scan.angles(0.0, 90.0, 10.0), config_dir(), 0.7)
    peak = min(curve, key=lambda p: p.peak_torque_n_m)
    ankle = scenario.read_yaml(config_dir() / 'ankle.yaml')

    def plantar_flexion(muscle: str, knee_deg: float) -> float:
        one = copy.deepcopy(ankle)
        one['stimulation'] = [b for b in one['stimulation'] if b['channels'] == [muscle]]
        one['body']['joint_angles_rad']['right_knee'] = math.radians(knee_deg)
        tau = engine.run(scenario.from_mapping(one, config_dir())).torque(
            'right_ankle_dorsiflexion')
        return float(-tau.min())
    return {'peak_angle_deg': peak.angle_deg, 'peak_torque_n_m': -peak.peak_torque_n_m,
            **{f'{m}_ratio': plantar_flexion(f'right_{m}', 90.0) / plantar_flexion(
                f'right_{m}', 0.0) for m in ('gastrocnemius', 'soleus')}}


# Moment arms against the source model's own curves (fes_sim.body.gait2392: gait2392's
# kinematics written out from its .osim data; Delp et al. 1990), over these angles (deg):
# knee flexion 0-120 deg, ankle dorsiflexion -30 to +15 deg.
SOURCE_KNEE_DEG = tuple(float(a) for a in range(0, 121, 5))
SOURCE_ANKLE_DEG = tuple(float(a) for a in range(-30, 16, 3))
# Knee muscles: fes_sim's paths on the source's leg lengths use the source's points,
# splines and knee kinematics, so they must give its knee moment arms; the band is the
# largest difference allowed (mm) [chosen: 1e4 times the central difference's numerical
# error of about 1e-6 mm, and 40 times below the 0.4 mm that a 1 % error in the femur
# scale makes (the default subject's 6.7 % longer femur moves the vasti's by 2.75 mm)].
SOURCE_KNEE_BAND_MM = 0.01
# Ankle muscles: fes_sim turns the ankle about Human 36's dorsiflexion axis, gait2392
# about its own oblique axis (11.7 deg away). The largest difference allowed, as a
# fraction of the source's largest moment arm over the range [chosen: a quarter of the
# 20 % between-subject spread of MOMENT_ARM_TOLERANCE, so that the model difference stays
# small beside the data it is compared with].
SOURCE_ANKLE_BAND_FRACTION = 0.05


def source_model_differences() -> dict[str, tuple[float, float]]:
    """Largest |fes_sim - gait2392| moment arm (mm) and largest |gait2392| arm (mm) per muscle.

    Vasti and hamstrings at the knee over SOURCE_KNEE_DEG; gastrocnemius and
    tibialis anterior at the ankle over SOURCE_ANKLE_DEG, knee straight.
    fes_sim's arms are those of its path geometry on the source model's own
    leg lengths (``PathGeometry.unscaled()``), the standing posture with only
    that joint turned; gait2392's are central differences of its muscle
    lengths in its own frames (:func:`fes_sim.body.gait2392.moment_arm`),
    both in fes_sim's sign convention.
    """
    import math

    from fes_sim.body import gait2392
    from fes_sim.body.paths.config import read_config
    from fes_sim.body.paths.geometry import PathGeometry
    from fes_sim.body.urdf import JOINT_NAMES
    config = read_config()
    geometry = PathGeometry.from_config(config).unscaled()
    out = {}
    for muscle, joint, angles in (('vasti', 'knee', SOURCE_KNEE_DEG),
                                  ('hamstrings', 'knee', SOURCE_KNEE_DEG),
                                  ('gastrocnemius', 'ankle_dorsiflexion', SOURCE_ANKLE_DEG),
                                  ('tibialis_anterior', 'ankle_dorsiflexion', SOURCE_ANKLE_DEG)):
        name = f'right_{muscle}'
        row, column = geometry.muscle_names.index(name), JOINT_NAMES.index(f'right_{joint}')
        worst = largest = 0.0
        for angle in angles:
            q = np.zeros(len(JOINT_NAMES))
            q[column] = math.radians(angle)
            ours = float(geometry.moment_arms(q)[row, column])
            source = gait2392.moment_arm(config, name, joint, math.radians(angle))
            worst = max(worst, abs(ours - source))
            largest = max(largest, abs(source))
        out[muscle] = (1e3 * worst, 1e3 * largest)
    return out


def source_model_checks() -> list[Check]:
    """Return the moment arms against gait2392's own curves (largest difference, mm)."""
    found = []
    knee = f'{SOURCE_KNEE_DEG[0]:.0f}-{SOURCE_KNEE_DEG[-1]:.0f} deg'
    ankle = f'{SOURCE_ANKLE_DEG[0]:+.0f} to {SOURCE_ANKLE_DEG[-1]:+.0f} deg'
    for muscle, (worst, largest) in source_model_differences().items():
        label = muscle.replace('_', ' ')
        if muscle in ('vasti', 'hamstrings'):
            found.append(Check(f'lower limb: {label} knee moment arm vs gait2392, {knee}, '
                               'largest difference',
                               (worst,), ((0.0, SOURCE_KNEE_BAND_MM),), 'mm',
                               f'< {SOURCE_KNEE_BAND_MM} mm (gait2392, Delp 1990)', digits=4))
        else:
            band = SOURCE_ANKLE_BAND_FRACTION * largest
            found.append(Check(f'lower limb: {label} ankle moment arm vs gait2392, {ankle}, '
                               'largest difference',
                               (worst,), ((0.0, band),), 'mm',
                               f'< {band:.1f} mm = {SOURCE_ANKLE_BAND_FRACTION:.0%} of '
                               f'{largest:.1f} mm (gait2392, Delp 1990)', digits=2))
    return found


def lower_limb_checks() -> list[Check]:
    """Return the lower-limb figures beside their target bands (sources in docs/validation.md)."""
    tol = MOMENT_ARM_TOLERANCE
    band = f' +-{tol:.0%}'
    vasti = moment_arms_mm('right_vasti', 'right_knee', (10.0, 50.0), -1.0)
    hamstrings = moment_arms_mm('right_hamstrings', 'right_knee', (0.0, 50.0))
    gastrocnemius = moment_arms_mm('right_gastrocnemius', 'right_ankle_dorsiflexion', (0.0,),
                                   -1.0)
    tibialis = moment_arms_mm('right_tibialis_anterior', 'right_ankle_dorsiflexion',
                              (15.0, -30.0))
    figures = lower_limb_figures()
    return [
        Check('lower limb: vasti knee moment arm, 10 / 50 deg', vasti,
              around((47.1, 31.5), tol), 'mm', '47.1, 31.5 mm' + band, digits=1),
        Check('lower limb: hamstrings knee moment arm, 0 / 50 deg', hamstrings,
              ((20.0, 40.0),) * 2, 'mm', '20-40 mm', digits=1),
        Check('lower limb: gastrocnemius ankle moment arm, 0 deg', gastrocnemius,
              ((43.0, 56.0),), 'mm', '43-56 mm', digits=1),
        Check('lower limb: tibialis anterior ankle moment arm, +15 / -30 deg', tibialis,
              around((45.0, 29.0), tol), 'mm', '45, 29 mm' + band, digits=1),
        *source_model_checks(),
        Check('lower limb: knee extension torque-angle peak', (figures['peak_angle_deg'],),
              (KNEE_PEAK_ANGLE_DEG,), 'deg', '30-75 deg', digits=0),
        Check('lower limb: peak knee extension torque', (figures['peak_torque_n_m'],),
              (KNEE_PEAK_TORQUE_N_M,), 'N m', '40-200 N m (partly unconfirmed)', digits=1),
        Check('lower limb: gastrocnemius torque, knee 90 / 0 deg',
              (figures['gastrocnemius_ratio'],), ((0.0, 0.5),), '', '< 0.5', digits=3),
        Check('lower limb: soleus torque, knee 90 / 0 deg', (figures['soleus_ratio'],),
              ((0.99, 1.01),), '', '1 +-1%', digits=3)]


def format_table(found: 'list[Check]') -> str:
    """Format the checks as a table: check, fes_sim, target, verdict."""
    rows = [('check', 'fes_sim', 'target', 'verdict')] + \
        [(c.name, c.shown(), c.target, c.verdict) for c in found]
    widths = [max(len(row[i]) for row in rows) for i in range(3)]
    return '\n'.join(f'{a:<{widths[0]}}  {b:<{widths[1]}}  {c:<{widths[2]}}  {d}'.rstrip()
                     for a, b, c, d in rows)
