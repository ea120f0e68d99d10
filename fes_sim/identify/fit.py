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

A muscle with a voluntary drive also has its activation parameters
(``emd_s``, ``gamma1``, ``gamma2``, ``shape_a``; docs/emg.md) to fit, from its
EMG (the drive's) and the measured signal. The electromechanical delay acts in
whole exchange steps (emd_s rounded to steps), so the cost is a step function
of ``emd_s`` and has no useful derivative: the delay is searched over whole
steps instead (:func:`_delay_search`: a grid over its bounds, then single
steps downhill, the other parameters fitted again at each new delay until the
delay stays), and its Jacobian column is the central difference over one step
either side. Its standard error is the linearised one of that secant; it is
only meaningful when it exceeds a step.
"""

from dataclasses import asdict, dataclass, field, replace
import math
import time
from typing import Any, Mapping, Optional, Sequence

import numpy as np
from scipy.optimize import least_squares

from fes_sim.identify.parameters import ACTIVATION_PARAMS, build_spec, FitSpec
from fes_sim.identify.simulate import parse_signal, Signal, simulator, with_values
from fes_sim.keys import suggestion
from fes_sim.muscle.emg.activation import ActivationParams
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
# The delay search: at most this many grid points over emd_s's bounds, the others
# fitted at each [chosen: 10 ms apart over the default 0-100 ms; the search refines
# from the best by halving steps].
DELAY_GRID_POINTS = 11
# Units of the optimiser's gamma variables (_Coordinates) [chosen: the sum of the
# default gammas is about -2, the spread of published ones about 0.1].
GAMMA_SUM_SCALE = 1.0
GAMMA_SPREAD_SCALE = 0.01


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
    fitted_activation: Optional[ActivationParams] = field(repr=False, default=None)

    @property
    def residuals(self) -> np.ndarray:
        """Data minus fit at the data times (signal unit)."""
        return self.data - self.fitted

    def to_json(self) -> dict[str, Any]:
        """Return the FIT.json mapping (no traces; NaN and inf written as null)."""
        out = asdict(self)
        for key in ('t', 'data', 'fitted', 'fitted_params', 'fitted_activation'):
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
    row = scenario.muscle_names.index(muscle)
    base = scenario.muscle_params[row]
    drive = scenario.voluntary[row] if scenario.voluntary else None
    return build_spec(base, fit, start, bounds,
                      drive.activation if drive is not None else None)


@dataclass
class _Outcome:
    """One start's fit: scaled values x, Jacobian (N, p) in x, and least_squares' verdict."""

    x: np.ndarray
    cost: float
    jac: np.ndarray
    success: bool
    status: int
    message: str
    nfev: int
    active_mask: np.ndarray


class _Coordinates:
    """The optimiser's variables z, from the scaled parameters x (value / scale) and back.

    z is x, except where both gammas are fitted: the recursion sees them only as
    beta1 = gamma1 + gamma2 and beta2 = gamma1 gamma2, symmetric in the two, so on
    the line gamma1 = gamma2 the cost's gradient has no component that separates
    them and a fit that reaches it stays there. In their place z holds the sum
    s = gamma1 + gamma2 (scale :data:`GAMMA_SUM_SCALE`) and the squared spread
    q = (gamma1 - gamma2)^2 >= 0 (scale :data:`GAMMA_SPREAD_SCALE`): beta1 = s
    and beta2 = (s^2 - q)/4 are smooth in them, with no fold. Back: gamma1 =
    (s + sqrt(q))/2 >= gamma2 = (s - sqrt(q))/2, each clipped into its bounds.
    """

    def __init__(self, names: Sequence[str], scale: np.ndarray, lower: np.ndarray,
                 upper: np.ndarray) -> None:
        self.scale = scale
        self.lower_x, self.upper_x = lower, upper
        self.lower, self.upper = lower.copy(), upper.copy()
        self.pair = None
        if 'gamma1' in names and 'gamma2' in names:
            i, j = names.index('gamma1'), names.index('gamma2')
            self.pair = (i, j)
            lo = (lower[i] * scale[i], lower[j] * scale[j])
            hi = (upper[i] * scale[i], upper[j] * scale[j])
            self.lower[i], self.upper[i] = (sum(lo) / GAMMA_SUM_SCALE,
                                            sum(hi) / GAMMA_SUM_SCALE)
            self.lower[j] = 0.0
            self.upper[j] = (max(hi) - min(lo)) ** 2 / GAMMA_SPREAD_SCALE

    def _gammas(self, x: np.ndarray) -> tuple[float, float]:
        i, j = self.pair
        return float(x[i] * self.scale[i]), float(x[j] * self.scale[j])

    def to_z(self, x: np.ndarray) -> np.ndarray:
        z = np.array(x, dtype=float)
        if self.pair is not None:
            g1, g2 = self._gammas(x)
            i, j = self.pair
            z[i] = (g1 + g2) / GAMMA_SUM_SCALE
            z[j] = (g1 - g2) ** 2 / GAMMA_SPREAD_SCALE
        return z

    def to_x(self, z: np.ndarray) -> np.ndarray:
        x = np.array(z, dtype=float)
        if self.pair is not None:
            i, j = self.pair
            total = z[i] * GAMMA_SUM_SCALE
            spread = math.sqrt(max(z[j] * GAMMA_SPREAD_SCALE, 0.0))
            x[i] = min(max((total + spread) / 2 / self.scale[i], self.lower_x[i]),
                       self.upper_x[i])
            x[j] = min(max((total - spread) / 2 / self.scale[j], self.lower_x[j]),
                       self.upper_x[j])
        return x

    def jac_x(self, jac_z: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Return d residual / d x from d residual / d z at x (the chain rule)."""
        if self.pair is None:
            return jac_z
        i, j = self.pair
        g1, g2 = self._gammas(x)
        jac = jac_z.copy()
        ds = (self.scale[i] / GAMMA_SUM_SCALE, self.scale[j] / GAMMA_SUM_SCALE)
        dq = (2.0 * (g1 - g2) * self.scale[i] / GAMMA_SPREAD_SCALE,
              -2.0 * (g1 - g2) * self.scale[j] / GAMMA_SPREAD_SCALE)
        jac[:, i] = jac_z[:, i] * ds[0] + jac_z[:, j] * dq[0]
        jac[:, j] = jac_z[:, i] * ds[1] + jac_z[:, j] * dq[1]
        return jac

    def mask(self, active: np.ndarray) -> np.ndarray:
        """Which parameters ended at a bound, by x (the pair's by its clipped values)."""
        out = np.array(active, dtype=int)
        if self.pair is not None:
            out[list(self.pair)] = 0
        return out


def _delay_search(cost_of: Any, d: int, d_lo: int, d_hi: int) -> int:
    """Return the whole-step delay of least cost in [d_lo, d_hi], from a start d (steps).

    cost_of(g): the cost at delay g (steps), the other parameters fitted (the
    profile). A grid of at most :data:`DELAY_GRID_POINTS` over the bounds, the
    start among them; then around the best, steps of half the grid's spacing,
    halved down to one step, moving while a neighbour costs less.
    """
    count = min(DELAY_GRID_POINTS, d_hi - d_lo + 1)
    grid = sorted({int(round(v)) for v in np.linspace(d_lo, d_hi, count)} | {d})
    costs = {g: cost_of(g) for g in grid}
    best = min(costs, key=lambda g: (costs[g], abs(g - d)))
    step = max(1, (d_hi - d_lo) // max(count - 1, 1) // 2)
    while True:
        moved = False
        for g in (best - step, best + step):
            if d_lo <= g <= d_hi:
                cost = costs[g] if g in costs else costs.setdefault(g, cost_of(g))
                if cost < costs[best]:
                    best, moved = g, True
        if not moved:
            if step == 1:
                return best
            step = max(1, step // 2)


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
    dt = scenario.step_s
    row = scenario.muscle_names.index(muscle)
    drive = scenario.voluntary[row] if scenario.voluntary else None
    family_names = [n for n in names if n not in ACTIVATION_PARAMS]
    # The delay is fitted in whole steps (module docstring): its index in names, if fitted.
    delay = names.index('emd_s') if 'emd_s' in names else -1
    free = np.array([i for i in range(len(names)) if i != delay], dtype=np.int64)

    def split(x: np.ndarray) -> 'tuple[FamilyParams, ActivationParams | None]':
        values = dict(zip(names, x * scale))
        params = with_values(base, {n: values[n] for n in family_names})
        if drive is None:
            return params, None
        activation = replace(drive.activation, **{n: float(values[n]) for n in names
                                                  if n in ACTIVATION_PARAMS}).validated()
        return params, activation

    def model(x: np.ndarray) -> np.ndarray:
        return np.interp(t, sim.t, sim.trace(*split(x)))

    def residuals(x: np.ndarray) -> np.ndarray:
        return model(x) - y

    coords = _Coordinates(names, scale, lower, upper)

    def z_residuals(z: np.ndarray) -> np.ndarray:
        return residuals(coords.to_x(z))

    def at_delay(z: np.ndarray, d: int) -> np.ndarray:
        z = z.copy()
        z[delay] = d * dt / scale[delay]
        return z

    if delay >= 0:
        d_lo = int(math.ceil(spec.bounds[delay][0] / dt - 1e-9))
        d_hi = int(math.floor(spec.bounds[delay][1] / dt + 1e-9))
        if d_hi < d_lo:
            raise ValueError(f'--bounds: emd_s {spec.bounds[delay][0]:g}:'
                             f'{spec.bounds[delay][1]:g} s holds no whole exchange step of '
                             f'{dt:g} s')

    def fit_free(z0: np.ndarray) -> Any:
        """least_squares over every variable but the delay, from z0 (the delay as in z0)."""
        def free_residuals(w: np.ndarray) -> np.ndarray:
            z = z0.copy()
            z[free] = w
            return z_residuals(z)
        return least_squares(free_residuals, np.clip(z0[free], coords.lower[free],
                                                     coords.upper[free]),
                             bounds=(coords.lower[free], coords.upper[free]),
                             method='trf', diff_step=DIFF_STEP, ftol=TOLERANCE,
                             xtol=TOLERANCE, gtol=TOLERANCE,
                             max_nfev=MAX_EVALUATIONS_PER_PARAMETER * len(free))

    def fit_from(x0: np.ndarray) -> _Outcome:
        z = coords.to_z(x0)
        if delay < 0:
            res = fit_free(z)
            x = coords.to_x(res.x)
            return _Outcome(x, float(res.cost), coords.jac_x(res.jac, x), bool(res.success),
                            int(res.status), res.message,
                            int(res.nfev) + int(res.njev or 0) * len(names),
                            coords.mask(res.active_mask))
        d = min(max(int(round(x0[delay] * scale[delay] / dt)), d_lo), d_hi)
        nfev = 0
        fits: dict = {}     # delay (steps) -> (cost, z, least_squares result or None)

        def fit_at(g: int) -> float:
            """Cost at delay g with the other variables fitted, from the nearest fit's."""
            nonlocal nfev
            if g not in fits:
                near = min(fits, key=lambda h: (abs(h - g), h)) if fits else None
                zg = at_delay(fits[near][1] if near is not None else z, g)
                res = None
                if free.size:
                    res = fit_free(zg)
                    zg[free] = res.x
                    nfev += int(res.nfev) + int(res.njev or 0) * len(free)
                r = z_residuals(zg)
                nfev += 1
                fits[g] = (0.5 * float(r @ r), zg, res)
            return fits[g][0]
        d = _delay_search(fit_at, d, d_lo, d_hi)
        z = fits[d][1]
        res = fits[d][2]
        # The delay's column: a central difference over one step either side (one-sided
        # at a bound), in units of its scaled variable.
        r0 = z_residuals(z)
        up, down = min(d + 1, d_hi), max(d - 1, d_lo)
        column = np.zeros_like(r0)
        if up != down:
            column = (z_residuals(at_delay(z, up)) - z_residuals(at_delay(z, down))) / \
                ((up - down) * dt / scale[delay])
        nfev += 3
        jac = np.zeros((r0.size, len(names)))
        jac[:, delay] = column
        mask = np.zeros(len(names), dtype=int)
        mask[delay] = -1 if d == d_lo and d_lo < d_hi else 1 if d == d_hi and d_lo < d_hi else 0
        if res is not None:
            jac[:, free] = res.jac
            mask[free] = res.active_mask
            success, status, message = bool(res.success), int(res.status), res.message
        else:
            success, status, message = True, 1, 'the delay search ended at a least cost'
        x = coords.to_x(z)
        return _Outcome(x, 0.5 * float(r0 @ r0), coords.jac_x(jac, x), success, status,
                        f'{message} (electromechanical delay {d} steps, {d * dt:g} s)', nfev,
                        coords.mask(mask))

    best = None
    evaluations = 0
    for x0 in _start_points(spec, starts, seed):
        outcome = fit_from(np.clip(x0, lower, upper))
        evaluations += outcome.nfev
        if best is None or outcome.cost < best.cost:
            best = outcome
    assert best is not None
    values = best.x * scale
    if delay >= 0:
        values[delay] = round(values[delay] / dt) * dt    # whole steps, as the model uses it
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
        fitted_params=split(best.x)[0], fitted_activation=split(best.x)[1])
