"""Fit a muscle's model parameters to a measured signal, with their uncertainty.

Least squares on the residuals model(t_i) - y_i (signal units), with scipy's
trust-region reflective method inside the bounds, on the engine's own step
(:mod:`fes_sim.identify.simulate`); the model is interpolated linearly onto
the data times, never the data onto the model. Each parameter is optimised as
a multiple of its start value, so that all are of order 1.

Uncertainty, from the Jacobian J (N x p, signal units per parameter unit) at
the optimum: covariance C = s^2 (J^T J)^-1 with s^2 = sum(r^2)/(N - p)
(pseudo-inverse where J^T J is singular), standard errors sqrt(C_ii),
correlations C_ij / (se_i se_j). The statement in words
(:attr:`FitResult.identifiability`) names the pairs with
|correlation| >= :data:`CORRELATION_LIMIT` and the parameters whose standard
error exceeds :data:`RELATIVE_STDERR_LIMIT` of their value.
"""

from dataclasses import asdict, dataclass, field
import math
import time
from typing import Any, Mapping, Optional, Sequence

import numpy as np
from scipy.optimize import least_squares

from fes_sim.identify.parameters import build_spec, FitSpec
from fes_sim.identify.simulate import parse_signal, Signal, simulator, with_values
from fes_sim.keys import suggestion
from fes_sim.muscle.family import FamilyParams
from fes_sim.scenario import Scenario

# |correlation| from which two parameters count as not separated by the data [chosen:
# above 0.95 a 1 % change of one is made up by the other to within 0.3 % of the cost].
CORRELATION_LIMIT = 0.95
# Relative standard error from which a parameter counts as poorly determined [chosen].
RELATIVE_STDERR_LIMIT = 0.5
# Relative step of the finite-difference Jacobian, in units of the start values [chosen:
# well above the model's rounding and sub-step jitter (about 1e-10 relative), well below
# the parameters' curvature scale].
DIFF_STEP = 1e-6
# Stopping tolerances of least_squares on cost, step and gradient [chosen: noise-free
# synthetic data are recovered to better than 0.1 %].
TOLERANCE = 1e-10
# Largest number of model evaluations per start (each parameter's Jacobian column is one).
MAX_EVALUATIONS_PER_PARAMETER = 100


@dataclass
class FitResult:
    """A fit: the FIT.json fields (:meth:`to_json`) and the traces behind them."""

    muscle: str
    model: str
    signal: str
    params: dict[str, float]
    stderr: dict[str, Optional[float]]
    correlation: list[list[Optional[float]]]
    rmse: float
    r2: float
    n_samples: int
    converged: bool
    message: str
    identifiability: list[str]
    start: dict[str, float]
    bounds: dict[str, list[float]]
    cost: float
    evaluations: int
    starts: int
    wall_time_s: float
    unit: str
    t: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    data: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    fitted: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    fitted_params: Optional[FamilyParams] = field(repr=False, default=None)

    @property
    def residuals(self) -> np.ndarray:
        """Data minus fit at the data times (signal unit)."""
        return self.data - self.fitted

    def to_json(self) -> dict[str, Any]:
        """Return the FIT.json mapping (no traces; NaN and inf written as null)."""
        out = asdict(self)
        for key in ('t', 'data', 'fitted', 'fitted_params'):
            out.pop(key)
        return _json_safe(out)


def _json_safe(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def check_data(t: Any, y: Any, n_params: int,
               what: str = '--data') -> tuple[np.ndarray, np.ndarray]:
    """Return times (s) and values as float arrays; ValueError naming what is wrong."""
    t = np.asarray(t, dtype=float).reshape(-1)
    y = np.asarray(y, dtype=float).reshape(-1)
    if t.shape != y.shape:
        raise ValueError(f'{what}: {t.size} times but {y.size} values')
    keep = np.isfinite(t) & np.isfinite(y)
    t, y = t[keep], y[keep]
    if t.size <= n_params:
        raise ValueError(f'{what}: {t.size} finite samples, need more than the {n_params} '
                         f'fitted parameters')
    if t.min() < 0.0:
        raise ValueError(f'{what}: time must be >= 0 s (the start of the scenario), got '
                         f'{t.min():g} s')
    if np.any(np.diff(t) < 0.0):
        raise ValueError(f'{what}: times must not decrease')
    return t, y


def statistics(jac: np.ndarray, residuals: np.ndarray, scale: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, int]:
    """Return (standard errors, correlation matrix, rank) from the Jacobian.

    jac (N, p): d residual / d x with parameter = x * scale.
    """
    n, p = jac.shape
    j = jac / scale                       # d residual / d parameter (parameter units)
    dof = max(n - p, 1)
    s2 = float(residuals @ residuals) / dof
    u, sv, vt = np.linalg.svd(j, full_matrices=False)
    tol = sv.max() * max(n, p) * np.finfo(float).eps if sv.size else 0.0
    rank = int(np.sum(sv > tol))
    inv = np.where(sv > tol, 1.0 / np.where(sv > tol, sv, 1.0) ** 2, 0.0)
    cov = s2 * (vt.T * inv) @ vt
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid='ignore', divide='ignore'):
        corr = cov / np.outer(se, se)
    if rank < p:
        # Along the null space the data say nothing: those errors are unbounded.
        null = vt[rank:]
        for i in range(p):
            if np.any(np.abs(null[:, i]) > 1e-8):
                se[i] = math.inf
    np.fill_diagonal(corr, 1.0)
    return se, corr, rank


def identifiability_words(names: Sequence[str], values: np.ndarray, se: np.ndarray,
                          corr: np.ndarray, rank: int) -> list[str]:
    """Say in words which parameters these data determine and which they cannot separate."""
    lines = []
    p = len(names)
    if rank < p:
        lines.append(f'the data determine only {rank} combinations of the {p} parameters '
                     f'(the Jacobian has rank {rank})')
    for i in range(p):
        for k in range(i + 1, p):
            r = corr[i, k]
            if math.isfinite(r) and abs(r) >= CORRELATION_LIMIT:
                lines.append(f'{names[i]} and {names[k]} are not separated by these data '
                             f'(correlation {r:+.3f}): a change of one is largely made up by '
                             f'the other')
    for i, name in enumerate(names):
        relative = se[i] / abs(values[i]) if values[i] != 0.0 else math.inf
        if not math.isfinite(se[i]):
            lines.append(f'{name} is not determined by these data')
        elif relative > RELATIVE_STDERR_LIMIT:
            lines.append(f'{name} is poorly determined (standard error {100 * relative:.0f} % '
                         f'of its value)')
    if not lines:
        finite = corr[~np.eye(p, dtype=bool)] if p > 1 else np.zeros(0)
        largest = float(np.max(np.abs(finite))) if finite.size else 0.0
        worst = max(se[i] / abs(values[i]) for i in range(p) if values[i] != 0.0) \
            if any(values) else 0.0
        lines.append(f'every fitted parameter is determined by these data (largest '
                     f'|correlation| {largest:.3f}, largest standard error '
                     f'{100 * worst:.2g} % of its value)')
    return lines


def _start_points(spec: FitSpec, starts: int, seed: int) -> list[np.ndarray]:
    """Return the starting points: the given one, then points drawn inside the bounds."""
    scale = np.array(spec.scale)
    points = [np.array(spec.start) / scale]
    rng = np.random.default_rng(seed)
    for _ in range(starts - 1):
        x = []
        for lo, hi in spec.bounds:
            if lo > 0.0 or hi < 0.0:
                # Same sign: log-uniform (a scale parameter).
                sign = 1.0 if lo > 0.0 else -1.0
                a, b = sorted((math.log(abs(lo)), math.log(abs(hi))))
                x.append(sign * math.exp(rng.uniform(a, b)))
            else:
                x.append(rng.uniform(lo, hi))
        points.append(np.array(x) / scale)
    return points


def check_muscle(scenario: Scenario, muscle: str) -> None:
    """Raise ValueError naming ``muscle`` if the scenario has no muscle of that name."""
    names = list(scenario.muscle_names)
    if muscle not in names:
        raise ValueError(f'--muscle {muscle!r}: not a muscle of the scenario'
                         f'{suggestion(str(muscle), names)}; muscles: {", ".join(names)}')


def check_request(scenario: Scenario, muscle: str, fit: Sequence[str],
                  start: 'Mapping[str, float] | None' = None,
                  bounds: 'Mapping[str, tuple[float, float]] | None' = None) -> FitSpec:
    """Return the fit's parameters, starts and bounds; ValueError names a bad one."""
    check_muscle(scenario, muscle)
    base = scenario.muscle_params[scenario.muscle_names.index(muscle)]
    return build_spec(base, fit, start, bounds)


def identify(scenario: Scenario, muscle: str, t: Any, y: Any, fit: Sequence[str],
             signal: 'str | Signal' = 'force', start: 'Mapping[str, float] | None' = None,
             bounds: 'Mapping[str, tuple[float, float]] | None' = None, starts: int = 1,
             seed: int = 0) -> FitResult:
    """Fit parameters ``fit`` of ``muscle`` so that the scenario's ``signal`` matches (t, y).

    scenario: protocol, body and initial parameter values; t (s), y (the
    signal's unit, :data:`fes_sim.identify.simulate.SIGNAL_UNITS`): the
    measurement. start, bounds: per parameter (SI units); starts: number of
    starting points (the first is the scenario's values or ``start``, the
    others drawn inside the bounds with ``seed``). Bad input raises ValueError
    naming it; a fit that does not converge returns ``converged`` False and
    says why in ``message``.
    """
    began = time.perf_counter()
    sig = parse_signal(signal) if isinstance(signal, str) else signal
    if isinstance(starts, bool) or not isinstance(starts, int) or starts < 1:
        raise ValueError(f'--starts: must be a whole number >= 1, got {starts!r}')
    spec = check_request(scenario, muscle, fit, start, bounds)
    base = scenario.muscle_params[scenario.muscle_names.index(muscle)]
    t, y = check_data(t, y, len(spec.names))
    sim = simulator(scenario, muscle, sig, float(t[-1]))
    scale = np.array(spec.scale)
    lower = np.array([lo for lo, _ in spec.bounds]) / scale
    upper = np.array([hi for _, hi in spec.bounds]) / scale
    names = spec.names

    def model(x: np.ndarray) -> np.ndarray:
        params = with_values(base, dict(zip(names, x * scale)))
        return np.interp(t, sim.t, sim.trace(params))

    def residuals(x: np.ndarray) -> np.ndarray:
        return model(x) - y

    best = None
    evaluations = 0
    for x0 in _start_points(spec, starts, seed):
        x0 = np.clip(x0, lower, upper)
        res = least_squares(residuals, x0, bounds=(lower, upper), method='trf',
                            diff_step=DIFF_STEP, ftol=TOLERANCE, xtol=TOLERANCE,
                            gtol=TOLERANCE,
                            max_nfev=MAX_EVALUATIONS_PER_PARAMETER * len(names))
        evaluations += int(res.nfev) + int(res.njev or 0) * len(names)
        if best is None or res.cost < best.cost:
            best = res
    assert best is not None
    values = best.x * scale
    fitted = model(best.x)
    r = fitted - y
    se, corr, rank = statistics(best.jac, r, scale)
    ss_res = float(r @ r)
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    converged = bool(best.success and best.status > 0 and np.all(np.isfinite(values)))
    notes = [best.message]
    for i, name in enumerate(names):
        lo, hi = spec.bounds[i]
        if best.active_mask[i] != 0:
            notes.append(f'{name} ended at its {"lower" if best.active_mask[i] < 0 else "upper"}'
                         f' bound ({values[i]:g}): widen --bounds {name}=LO:HI if the data allow')
    if not converged:
        notes.insert(0, 'not converged')
    words = identifiability_words(names, values, se, corr, rank)
    return FitResult(
        muscle=muscle, model=base.family, signal=sig.name,
        params={n: float(v) for n, v in zip(names, values)},
        stderr={n: float(s) for n, s in zip(names, se)},
        correlation=[[float(c) for c in row] for row in corr],
        rmse=math.sqrt(ss_res / len(y)), r2=1.0 - ss_res / ss_tot if ss_tot > 0 else math.nan,
        n_samples=int(len(y)), converged=converged, message='; '.join(notes),
        identifiability=words, start=dict(zip(names, spec.start)),
        bounds={n: [float(lo), float(hi)] for n, (lo, hi) in zip(names, spec.bounds)},
        cost=float(best.cost), evaluations=evaluations, starts=starts,
        wall_time_s=time.perf_counter() - began, unit=sig.unit, t=t, data=y, fitted=fitted,
        fitted_params=with_values(base, dict(zip(names, values))))
