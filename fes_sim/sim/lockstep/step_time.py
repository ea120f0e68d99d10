"""Simulated time of the lockstep protocol: step index <-> ROS stamp, and its timeouts."""

import math
from typing import Optional

NS_PER_S = 1_000_000_000
# A permitted participant silent this long (s, wall) has stopped answering: with the
# coordinator's 0.1 s update period, detected within 2 s [chosen: a stalled run is
# to be reported within 2 s].
STALL_TIMEOUT_S = 1.5
# Longest wait (s, wall) for the run to start once every participant is up (has
# reported READY or WAITING: its code loaded and compiled) [chosen: discovery of a
# controller on this host takes well under 2 s; a user waiting for a forgotten one
# should hear of it within seconds].
STARTUP_TIMEOUT_S = 10.0
# Longest wait (s, wall) for every participant to come up at all: importing and, on a
# first run, compiling the kernels (about 16 s on a 2-core machine, more when loaded).
LOAD_TIMEOUT_S = 120.0
# Default and largest coordinator window (steps permitted ahead of the slowest
# participant; permits grow in quanta of half of it) [chosen: 128 makes the catch-up
# bursts of a paced run that lags the wall clock too long for free-running
# controllers, whose commands then land further from their stamps].
DEFAULT_WINDOW = 64
# A stamp within this of a step boundary is on it (ns); stamps carry whole ns.
_STAMP_TOL_NS = 1000


class StepTime:
    """Step index <-> ROS time stamp (sec, nanosec) for an exchange step dt (s)."""

    def __init__(self, dt: float) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f'step time: dt must be > 0 s, got {dt!r}')
        self.dt = dt
        self._dt_ns = dt * NS_PER_S
        self._tol_ns = min(_STAMP_TOL_NS, 0.25 * self._dt_ns)

    def t(self, k: int) -> float:
        """Return the simulated time of step k (s), as the engine computes it."""
        return k * self.dt

    def stamp_ns(self, k: int) -> int:
        return int(round(k * self._dt_ns))

    def stamp(self, k: int) -> tuple[int, int]:
        """(sec, nanosec) of t_k."""
        return divmod(int(round(k * self._dt_ns)), NS_PER_S)   # stamp_ns(k), inlined

    def step_of(self, sec: int, nanosec: int) -> Optional[int]:
        """Step index of a stamp, or None if it is not on a step boundary (or negative)."""
        ns = sec * NS_PER_S + nanosec
        k = int(round(ns / self._dt_ns))
        if k < 0 or abs(ns - int(round(k * self._dt_ns))) > self._tol_ns:   # stamp_ns(k)
            return None
        return k
