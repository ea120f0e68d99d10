"""Neural and muscle activation from EMG excitation (Lloyd & Besier 2003; Buchanan et al. 2004).

Excitation e (1, the normalised envelope) becomes neural activation u by the
critically damped second-order recursion of Lloyd & Besier (2003, J Biomech
36:765) and Buchanan, Lloyd, Manal & Besier (2004, J Appl Biomech 20:367),
run at the exchange step dt (labels A1-A4 are ours, not the papers')::

    u(t) = alpha e(t - d) - beta1 u(t - 1) - beta2 u(t - 2)          (A1)
    beta1 = gamma1 + gamma2,  beta2 = gamma1 gamma2                  (A2)
    alpha = 1 + beta1 + beta2                                        (A3)

The recursion's steady-state gain is alpha / (1 + beta1 + beta2), so A3
makes it 1. (The papers print the constraint as alpha - beta1 - beta2 = 1,
which is unit gain for the recursion written with plus signs; with the minus
signs above, unit gain needs alpha = 1 + beta1 + beta2, and that is used.)
The characteristic roots are -gamma1 and -gamma2 (stable for |gamma| < 1;
negative gammas give a non-oscillating twitch-like impulse response). d is
the electromechanical delay ``emd_s`` rounded to whole steps; e before t = 0
and u, u before the first step are 0 (at rest).

Muscle activation a from u (Lloyd & Besier 2003)::

    a = (exp(A u) - 1) / (exp(A) - 1),   -3 < A < 0                  (A4)

A = ``shape_a``; A = 0 is the limit a = u (taken exactly). Evaluated with
expm1 so that small |A| keeps its precision.
"""

from dataclasses import dataclass, fields
import math
from typing import Any, Mapping

import numpy as np


@dataclass(frozen=True)
class ActivationParams:
    """Activation dynamics of one muscle (scenario keys of the ``voluntary`` block).

    The gammas are per exchange step: the defaults are for dt = 1 ms.
    """

    emd_s: float = 0.04      # s, electromechanical delay d [chosen within Lloyd & Besier
    #                          2003's 10-100 ms; Cavanagh & Komi 1979 measured about 50 ms]
    gamma1: float = -0.96    # 1, first root is -gamma1 [chosen within Lloyd & Besier
    #                          2003's |gamma| < 1: critically damped with gamma2, twitch
    #                          response peaking 24 ms after an impulse at dt = 1 ms]
    gamma2: float = -0.96    # 1, second root is -gamma2 [chosen: as gamma1]
    shape_a: float = -1.5    # 1, non-linearity A [chosen: middle of Lloyd & Besier 2003's
    #                          -3 < A < 0]

    def validated(self) -> 'ActivationParams':
        """Return self, or raise ValueError naming the first inadmissible field."""
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not math.isfinite(value):
                raise ValueError(f'{f.name}: must be a finite number, got {value!r}')
        if not 0.0 <= self.emd_s <= 1.0:
            raise ValueError(f'emd_s: electromechanical delay must be in [0, 1] s, '
                             f'got {self.emd_s!r} s')
        for name in ('gamma1', 'gamma2'):
            if not abs(getattr(self, name)) < 1.0:
                raise ValueError(f'{name}: must satisfy |{name}| < 1 (a stable recursion), '
                                 f'got {getattr(self, name)!r}')
        if not -3.0 < self.shape_a <= 0.0:
            raise ValueError(f'shape_a: must be in (-3, 0] (0: linear, a = u), '
                             f'got {self.shape_a!r}')
        return self

    @property
    def beta1(self) -> float:
        """A2: beta1 = gamma1 + gamma2 (1)."""
        return self.gamma1 + self.gamma2

    @property
    def beta2(self) -> float:
        """A2: beta2 = gamma1 gamma2 (1)."""
        return self.gamma1 * self.gamma2

    @property
    def alpha(self) -> float:
        """A3: alpha = 1 + beta1 + beta2, the unit steady-state gain (1)."""
        return 1.0 + self.beta1 + self.beta2

    def delay_steps(self, dt: float) -> int:
        """Return d in exchange steps of dt (s): emd_s rounded to the nearest whole step."""
        return int(round(self.emd_s / dt))


def activation_params(values: Mapping[str, Any], where: str = 'voluntary') -> ActivationParams:
    """:class:`ActivationParams` with ``values`` replacing defaults; ValueError names the key."""
    known = [f.name for f in fields(ActivationParams)]
    for name in values:
        if name not in known:
            raise ValueError(f'{where}: no activation parameter {name!r}; '
                             f'known: {", ".join(known)}')
    try:
        return ActivationParams(**dict(values)).validated()
    except ValueError as err:
        raise ValueError(f'{where}.{err}') from None


def muscle_activation(u: float, shape_a: float) -> float:
    """A4: a = (exp(A u) - 1)/(exp(A) - 1) (1); A = 0 gives a = u."""
    if shape_a == 0.0:
        return u
    return math.expm1(shape_a * u) / math.expm1(shape_a)


class NeuralActivation:
    """A1-A4 for several muscles at the exchange step dt (s), state kept between steps.

    :meth:`step` takes the excitation e(t_k) (1, one per muscle) and returns
    a(t_k); the delay line holds the last d excitations.
    """

    def __init__(self, params: 'list[ActivationParams]', dt: float) -> None:
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            raise ValueError(f'activation: dt must be a positive number (s), got {dt!r}')
        self.params = [p.validated() for p in params]
        self.dt = float(dt)
        self.delays = [p.delay_steps(self.dt) for p in self.params]
        self._coefficients = [(p.alpha, p.beta1, p.beta2, p.shape_a) for p in self.params]
        self.reset()

    def reset(self) -> None:
        """At rest: no excitation in the delay lines, u(t-1) = u(t-2) = 0."""
        self._lines = [[0.0] * d for d in self.delays]
        self._head = [0] * len(self.params)
        self.u1 = np.zeros(len(self.params))   # u(t - 1)
        self.u2 = np.zeros(len(self.params))   # u(t - 2)
        self.u = np.zeros(len(self.params))
        self.a = np.zeros(len(self.params))

    def step(self, e: Any) -> np.ndarray:
        """Advance one exchange step with excitations ``e`` (1); return a (a new array)."""
        e = np.asarray(e, dtype=float).reshape(-1)
        if e.shape[0] != len(self.params):
            raise ValueError(f'activation: {e.shape[0]} excitations for '
                             f'{len(self.params)} muscles')
        if not np.isfinite(e).all():
            raise ValueError('activation: excitation must be finite')
        for m, (alpha, beta1, beta2, shape_a) in enumerate(self._coefficients):
            line = self._lines[m]
            if line:
                head = self._head[m]
                delayed = line[head]
                line[head] = float(e[m])
                self._head[m] = (head + 1) % len(line)
            else:
                delayed = float(e[m])
            u = alpha * delayed - beta1 * self.u1[m] - beta2 * self.u2[m]
            self.u2[m] = self.u1[m]
            self.u1[m] = u
            self.u[m] = u
            self.a[m] = muscle_activation(u, shape_a)
        return self.a.copy()


def activation_sequence(e: Any, dt: float, params: ActivationParams) -> np.ndarray:
    """Return a(t_k) (1) of one muscle's excitations e(t_k), k = 0, 1, ..., clipped to [0, 1].

    The numbers of :class:`NeuralActivation` stepped once per excitation and
    clipped as the muscles take it (:class:`fes_sim.sim.voluntary.VoluntaryDrives`),
    bit for bit, in one plain loop (no per-step array handling): the
    identification runs it once per model evaluation.
    """
    e = np.asarray(e, dtype=float).reshape(-1)
    if not np.isfinite(e).all():
        raise ValueError('activation: excitation must be finite')
    params = params.validated()
    alpha, beta1, beta2, shape_a = params.alpha, params.beta1, params.beta2, params.shape_a
    d = params.delay_steps(dt)
    delayed = np.concatenate([np.zeros(min(d, e.size)), e[:max(e.size - d, 0)]]).tolist()
    out = [0.0] * e.size
    u1 = u2 = 0.0
    for k, x in enumerate(delayed):
        u = alpha * x - beta1 * u1 - beta2 * u2
        u2 = u1
        u1 = u
        out[k] = muscle_activation(u, shape_a)
    return np.clip(np.array(out), 0.0, 1.0)


def activation(e: Any, dt: float, params: ActivationParams) -> tuple[np.ndarray, np.ndarray]:
    """Return (u, a) (1) of one muscle's excitation sequence e (1, one per exchange step)."""
    e = np.asarray(e, dtype=float).reshape(-1)
    recursion = NeuralActivation([params], dt)
    u = np.empty(e.shape[0])
    a = np.empty(e.shape[0])
    for k in range(e.shape[0]):
        a[k] = recursion.step(e[k:k + 1])[0]
        u[k] = recursion.u[0]
    return u, a
