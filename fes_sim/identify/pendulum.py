"""The passive knee fitted to the published pendulum (Wartenberg) trace.

The target (docs/validation.md): seated, the shank released 1.06 rad from
rest, flexion peaks 0.94, 0.60, 0.38, 0.26 rad from rest and first periods
1.10, 1.10, 1.09 s (one published trace). What is published is these seven
figures, not the trace itself, so the fit is to them: residuals are the
relative differences of the model's peaks and periods from the published
ones, the figures :func:`fes_sim.cli.validation.pendulum_figures` measures.

The model is the shipped config/pendulum.yaml: the default subject's shank
and foot as a rigid pendulum about the knee (inertia, gravity moment and rest
angle from the body model), viscous damping b (N m s/rad) and the Andersen
1999 knee ligament moment scaled by s (1 = as published). Two fits:

- **damping alone** (s = 1), which a scenario can set today
  (``body.passive.damping_n_m_s_per_rad``), run through the engine;
- **damping and ligament stiffness scale**, run by :func:`swing`, the knee
  alone with the engine's hinge arithmetic (RK4 with the body's sub-steps;
  equal to the engine to rounding at s = 1, test_identify_pendulum.py).

    .venv/bin/python -m fes_sim.identify.pendulum
"""

import copy
from dataclasses import dataclass
import math
import sys
from typing import Optional, Sequence

from numba import njit
import numpy as np
from scipy.optimize import least_squares

from fes_sim import scenario
from fes_sim.body.passive import andersen_knee_ligament_moment
from fes_sim.files import config_dir

RELEASE_FROM_REST_RAD = 1.06
PEAKS_RAD = (0.94, 0.60, 0.38, 0.26)
PERIODS_S = (1.10, 1.10, 1.09)
JOINT = 'right_knee'
# Search ranges [chosen]: damping around the 0.1-0.8 N m s/rad usually quoted for the
# knee; the ligament moment from off (0) to five times Andersen 1999's.
DAMPING_BOUNDS = (0.01, 2.0)
LIGAMENT_SCALE_BOUNDS = (0.0, 5.0)


@njit(cache=True, nogil=True)
def _acceleration(q, v, inertia, g_cos, g_sin, damping, ligament_scale):
    t = -g_cos * math.cos(q) - g_sin * math.sin(q) - damping * v
    if ligament_scale != 0.0:
        t += ligament_scale * andersen_knee_ligament_moment(q)
    return t / inertia


@njit(cache=True, nogil=True)
def _swing(q0, inertia, g_cos, g_sin, damping, ligament_scale, dt, substeps, n):
    q = np.empty(n + 1)
    v = np.empty(n + 1)
    q[0] = q0
    v[0] = 0.0
    qj = q0
    vj = 0.0
    h = dt / substeps
    for k in range(n):
        for _ in range(substeps):
            a1 = _acceleration(qj, vj, inertia, g_cos, g_sin, damping, ligament_scale)
            v2 = vj + 0.5 * h * a1
            a2 = _acceleration(qj + 0.5 * h * vj, v2, inertia, g_cos, g_sin, damping,
                               ligament_scale)
            v3 = vj + 0.5 * h * a2
            a3 = _acceleration(qj + 0.5 * h * v2, v3, inertia, g_cos, g_sin, damping,
                               ligament_scale)
            v4 = vj + h * a3
            a4 = _acceleration(qj + h * v3, v4, inertia, g_cos, g_sin, damping,
                               ligament_scale)
            qj += h / 6.0 * (vj + 2.0 * v2 + 2.0 * v3 + v4)
            vj += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        q[k + 1] = qj
        v[k + 1] = vj
    return q, v


@dataclass(frozen=True)
class Knee:
    """The pendulum of config/pendulum.yaml: inertia (kg m^2), gravity terms (N m), rest (rad)."""

    inertia: float
    g_cos: float
    g_sin: float
    rest_rad: float
    dt: float
    substeps: int
    n: int

    @classmethod
    def of_scenario(cls) -> 'Knee':
        """Return the shipped pendulum scenario's knee, from the body model."""
        from fes_sim.sim.engine import Engine
        probe = Engine(scenario.load(config_dir() / 'pendulum.yaml'))
        p = probe.body.pendulum_parameters(JOINT)
        # G(q) = R cos(q - phi), phi = rest + pi/2 (Body.pendulum_parameters).
        phi = p.equilibrium_rad + 0.5 * math.pi
        cfg = probe.body.config
        return cls(p.inertia_kg_m2, p.gravity_moment_n_m * math.cos(phi),
                   p.gravity_moment_n_m * math.sin(phi), p.equilibrium_rad, cfg.dt_s,
                   cfg.substeps, probe.scenario.n_steps)

    def swing(self, damping: float, ligament_scale: float = 1.0
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t s, q rad, v rad/s) of the shank released RELEASE_FROM_REST_RAD below rest."""
        q, v = _swing(self.rest_rad - RELEASE_FROM_REST_RAD, self.inertia, self.g_cos,
                      self.g_sin, float(damping), float(ligament_scale), self.dt,
                      self.substeps, self.n)
        return np.arange(self.n + 1) * self.dt, q, v


def figures(t: np.ndarray, q_from_rest: np.ndarray, v: np.ndarray) -> tuple[list, list]:
    """(flexion peaks rad from rest, periods s) of a swing, as fes-sim validate measures them."""
    turns = np.flatnonzero(np.diff(np.sign(v)) != 0) + 1
    peaks = turns[q_from_rest[turns] > 0.0]
    return ([float(x) for x in q_from_rest[peaks][:len(PEAKS_RAD)]],
            [float(x) for x in np.diff(t[peaks])[:len(PERIODS_S)]])


def misfit(peaks: Sequence[float], periods: Sequence[float]) -> np.ndarray:
    """Relative differences of the model's peaks and periods from the published ones."""
    got = list(peaks) + [0.0] * (len(PEAKS_RAD) - len(peaks))
    per = list(periods) + [0.0] * (len(PERIODS_S) - len(periods))
    return np.concatenate([np.array(got) / PEAKS_RAD - 1.0, np.array(per) / PERIODS_S - 1.0])


def engine_figures(damping: float) -> tuple[list, list]:
    """Peaks and periods of the engine's run of config/pendulum.yaml with ``damping``."""
    from fes_sim.sim import engine
    data = copy.deepcopy(scenario.read_yaml(config_dir() / 'pendulum.yaml'))
    knee = Knee.of_scenario()
    data['body']['joint_angles_rad'] = {JOINT: knee.rest_rad - RELEASE_FROM_REST_RAD}
    data['body']['passive']['damping_n_m_s_per_rad'] = float(damping)
    result = engine.run(scenario.from_mapping(data, config_dir()))
    column = result.joint_names.index(JOINT)
    return figures(result.t, result.position[:, column] - knee.rest_rad,
                   result.velocity[:, column])


@dataclass(frozen=True)
class PendulumFit:
    """A fit of the passive knee: values, standard errors, the figures it gives, the misfit."""

    names: tuple[str, ...]
    values: tuple[float, ...]
    stderr: tuple[float, ...]
    peaks_rad: tuple[float, ...]
    periods_s: tuple[float, ...]
    rms_relative: float
    converged: bool


def _fit(names: tuple, x0: Sequence[float], bounds: Sequence[tuple], run) -> PendulumFit:
    lower = np.array([b[0] for b in bounds])
    upper = np.array([b[1] for b in bounds])

    def residuals(x: np.ndarray) -> np.ndarray:
        return misfit(*run(*x))
    res = least_squares(residuals, np.array(x0, dtype=float), bounds=(lower, upper),
                        method='trf', diff_step=1e-4, x_scale='jac')
    n, p = res.fun.size, res.x.size
    s2 = float(res.fun @ res.fun) / max(n - p, 1)
    cov = s2 * np.linalg.pinv(res.jac.T @ res.jac)
    peaks, periods = run(*res.x)
    return PendulumFit(names, tuple(float(v) for v in res.x),
                       tuple(float(math.sqrt(max(c, 0.0))) for c in np.diag(cov)),
                       tuple(peaks), tuple(periods),
                       float(np.sqrt(np.mean(res.fun ** 2))), bool(res.success))


def fit_damping() -> PendulumFit:
    """Damping alone (ligament as published), through the engine: what a scenario can set."""
    return _fit(('damping_n_m_s_per_rad',), [0.3], [DAMPING_BOUNDS], engine_figures)


def fit_damping_and_ligament(knee: Optional[Knee] = None) -> PendulumFit:
    """Damping and the ligament moment's scale, on the knee alone (:meth:`Knee.swing`)."""
    knee = knee or Knee.of_scenario()

    def run(damping: float, scale: float) -> tuple[list, list]:
        t, q, v = knee.swing(damping, scale)
        return figures(t, q - knee.rest_rad, v)
    return _fit(('damping_n_m_s_per_rad', 'ligament_scale'), [0.3, 1.0],
                [DAMPING_BOUNDS, LIGAMENT_SCALE_BOUNDS], run)


def shipped() -> PendulumFit:
    """Return the shipped scenario's figures (damping 0.3 N m s/rad, ligament as published)."""
    peaks, periods = engine_figures(0.3)
    r = misfit(peaks, periods)
    return PendulumFit(('damping_n_m_s_per_rad',), (0.3,), (0.0,), tuple(peaks),
                       tuple(periods), float(np.sqrt(np.mean(r ** 2))), True)


def format_fits(fits: 'dict[str, PendulumFit]') -> str:
    """Markdown table of the fits beside the published figures."""
    rows = ['| model | values | flexion peaks (rad from rest) | periods (s) | rms misfit |',
            '|---|---|---|---|---|',
            '| published trace | | ' + ', '.join(f'{x:.2f}' for x in PEAKS_RAD) + ' | '
            + ', '.join(f'{x:.2f}' for x in PERIODS_S) + ' | |']
    for label, f in fits.items():
        values = ', '.join(f'{n} = {v:.3f} +- {s:.3f}' if s else f'{n} = {v:.3f}'
                           for n, v, s in zip(f.names, f.values, f.stderr))
        rows.append(f'| {label} | {values} | ' + ', '.join(f'{x:.2f}' for x in f.peaks_rad)
                    + ' | ' + ', '.join(f'{x:.3f}' for x in f.periods_s)
                    + f' | {100 * f.rms_relative:.1f} % |')
    return '\n'.join(rows)


def main() -> int:
    """Print the shipped pendulum and both fits beside the published trace."""
    fits = {'shipped (damping 0.3, ligament as published)': shipped(),
            'fitted: damping (engine)': fit_damping(),
            'fitted: damping and ligament scale': fit_damping_and_ligament()}
    print(format_fits(fits))
    return 0


if __name__ == '__main__':
    sys.exit(main())
