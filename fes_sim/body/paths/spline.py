"""Cubic splines of the source model's functions: coefficients, evaluation, joint functions.

The lower-limb file stores its moving points and the knee translation as
OpenSim ``SimmSpline`` knots and values (gait2392; Delp et al. 1990).
:func:`fmm_spline` gives their coefficients, :func:`spline_at` evaluates
them compiled (straight lines of the end slopes outside the knots), and a
:class:`JointFunction` is one such spline of a Human 36 joint angle, mapped
to a Human 36 segment frame.
"""

from dataclasses import dataclass
from typing import Sequence

from numba import njit
import numpy as np


def fmm_spline(x: Sequence[float], y: Sequence[float],
               where: str = 'spline') -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cubic spline coefficients (b, c, d) of Forsythe, Malcolm & Moler (1977).

    y(t) = y_i + b_i dt + c_i dt^2 + d_i dt^3 on [x_i, x_{i+1}], dt = t - x_i.
    End conditions: the third derivative at each end matches that of the
    cubic through the four end points (n >= 4); two points give a line.
    This is the spline of OpenSim's ``SimmSpline`` (SIMM's), which stores the
    source model's functions. ValueError names ``where`` if x is not strictly
    increasing or has fewer than 2 points.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = len(x)
    if n < 2 or y.shape != x.shape:
        raise ValueError(f'{where}: needs at least 2 knots and as many values, got '
                         f'{len(x)} knots and {len(y)} values')
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError(f'{where}: knots and values must be finite')
    if np.any(np.diff(x) <= 0.0):
        raise ValueError(f'{where}: knots must be strictly increasing, got {list(x)}')
    b = np.zeros(n)
    c = np.zeros(n)
    d = np.zeros(n)
    if n < 3:
        b[:] = (y[1] - y[0]) / (x[1] - x[0])
        return b, c, d
    last = n - 1
    # Tridiagonal system for the second-derivative terms c (b: diagonal, d: off-diagonal).
    d[0] = x[1] - x[0]
    c[1] = (y[1] - y[0]) / d[0]
    for i in range(1, last):
        d[i] = x[i + 1] - x[i]
        b[i] = 2.0 * (d[i - 1] + d[i])
        c[i + 1] = (y[i + 1] - y[i]) / d[i]
        c[i] = c[i + 1] - c[i]
    b[0] = -d[0]
    b[last] = -d[n - 2]
    c[0] = 0.0
    c[last] = 0.0
    if n > 3:
        c[0] = c[2] / (x[3] - x[1]) - c[1] / (x[2] - x[0])
        c[last] = c[n - 2] / (x[last] - x[n - 3]) - c[n - 3] / (x[n - 2] - x[n - 4])
        c[0] = c[0] * d[0] * d[0] / (x[3] - x[0])
        c[last] = -c[last] * d[n - 2] * d[n - 2] / (x[last] - x[n - 4])
    for i in range(1, n):
        t = d[i - 1] / b[i - 1]
        b[i] -= t * d[i - 1]
        c[i] -= t * c[i - 1]
    c[last] /= b[last]
    for i in range(n - 2, -1, -1):
        c[i] = (c[i] - d[i] * c[i + 1]) / b[i]
    b[last] = (y[last] - y[n - 2]) / d[n - 2] + d[n - 2] * (c[n - 2] + 2.0 * c[last])
    for i in range(last):
        b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i])
        d[i] = (c[i + 1] - c[i]) / d[i]
        c[i] = 3.0 * c[i]
    c[last] = 3.0 * c[last]
    d[last] = d[n - 2]
    return b, c, d


@njit(cache=True, nogil=True)
def spline_at(knots, y, b, c, d, start, n, t):
    """(value, slope) of the spline stored at [start, start + n) of the flat arrays, at t.

    Outside the knots: the straight line of the end slope (as OpenSim's SimmSpline).
    """
    last = start + n - 1
    if t <= knots[start]:
        return y[start] + (t - knots[start]) * b[start], b[start]
    if t >= knots[last]:
        return y[last] + (t - knots[last]) * b[last], b[last]
    lo = start
    hi = last
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if t >= knots[mid]:
            lo = mid
        else:
            hi = mid
    dt = t - knots[lo]
    value = y[lo] + dt * (b[lo] + dt * (c[lo] + dt * d[lo]))
    slope = b[lo] + dt * (2.0 * c[lo] + 3.0 * d[lo] * dt)
    return value, slope


@dataclass(frozen=True)
class JointFunction:
    """f(q) = offset + gain * s(sign * q): a source spline s in the coordinate of ``joint``.

    knots, values: the source spline (its own coordinate, e.g. gait2392's
    knee_angle in rad; values in m). sign maps Human 36's angle to the source
    coordinate; gain (scale, frame sign) and offset (m) map the value.
    """

    joint: str
    knots: tuple[float, ...]
    values: tuple[float, ...]
    sign: float = 1.0
    gain: float = 1.0
    offset: float = 0.0

    def coefficients(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return the FMM spline coefficients b, c, d of the source spline."""
        return fmm_spline(self.knots, self.values, f'{self.joint} spline')

    def evaluate(self, q_rad: float) -> tuple[float, float]:
        """(f, df/dq) at Human 36 angle q (rad): m, m/rad."""
        b, c, d = self.coefficients()
        x = np.asarray(self.knots)
        y = np.asarray(self.values)
        value, slope = spline_at(x, y, b, c, d, 0, len(x), self.sign * q_rad)
        return self.offset + self.gain * value, self.gain * self.sign * slope
