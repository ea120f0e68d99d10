"""What the couplings' fused loops share: the stimulation schedule as arrays, the run's logs.

A fused loop runs exchange steps k_start..k_stop-1 of
:meth:`fes_sim.sim.engine.Engine.step` in one compiled call, with the very
compiled sides of its coupling in the same order, so its numbers equal the
step-by-step engine's and the nodes' exactly: one loop per coupling
(:func:`fes_sim.sim.coupling.arms.fused_arm_steps`,
:func:`fes_sim.sim.coupling.paths.fused_path_steps`), each taking the body's
compiled step as an argument (:mod:`fes_sim.body.compiled_step`). Each
applies the schedule's settings due at step k (:func:`apply_events`) and
writes the state after step k into row k + 1 of the run's logs
(:func:`log_step`) if asked to.
"""

from typing import Sequence

from numba import njit
import numpy as np

from fes_sim.stimulation.protocols import Schedule
from fes_sim.stimulation.protocols import TIME_TOL as STIMULATION_TIME_TOL


@njit(cache=True, nogil=True, inline='always')
def apply_events(k, ev_step, ev_row, ev_pw, ev_amp, ev_freq, ev_next, pw, amp, freq):
    """Hold every setting due at step k (the schedule as arrays, from ``ev_next`` on).

    Returns the index of the next event not yet applied.
    """
    while ev_next < ev_step.shape[0] and ev_step[ev_next] <= k:
        row = ev_row[ev_next]
        pw[row] = ev_pw[ev_next]
        amp[row] = ev_amp[ev_next]
        freq[row] = ev_freq[ev_next]
        ev_next += 1
    return ev_next


@njit(cache=True, nogil=True, inline='always')
def log_step(row, q, v, tau_free, tau_held, state, out, q_log, v_log, tf_log, th_log,
             state_log, out_log):
    """Write the state after a step into row ``row`` of the run's logs."""
    q_log[row] = q
    v_log[row] = v
    tf_log[row] = tau_free
    th_log[row] = tau_held
    state_log[row] = state
    out_log[row] = out


def event_arrays(schedule: Schedule, dt: float, names: Sequence[str]) -> tuple[np.ndarray, ...]:
    """Return the schedule as arrays: step index of each setting, row in ``names``, values.

    (steps, rows, pulse widths s, intensities A, frequencies Hz), as the
    fused loops take them; dt (s) the exchange step.
    """
    events = schedule.events
    steps = np.empty(len(events), dtype=np.int64)
    for i, e in enumerate(events):
        k = max(0, int(np.ceil((e.time - STIMULATION_TIME_TOL) / dt)))
        # The exact rule of Schedule.due: applied at the first k with e.time <= k dt + tol.
        while k > 0 and e.time <= (k - 1) * dt + STIMULATION_TIME_TOL:
            k -= 1
        while e.time > k * dt + STIMULATION_TIME_TOL:
            k += 1
        steps[i] = k
    names = list(names)
    rows = np.array([names.index(e.channel) for e in events], dtype=np.int64)
    values = np.array([[e.pulse_width, e.intensity, e.frequency] for e in events]).reshape(-1, 3)
    return steps, rows, values[:, 0].copy(), values[:, 1].copy(), values[:, 2].copy()


# A schedule of no event and logs never written: the stimulation held in the muscles.
NO_EVENTS = (np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64), np.empty(0),
             np.empty(0), np.empty(0))
NO_LOGS = (np.empty((1, 1)), np.empty((1, 1)), np.empty((1, 1)), np.empty((1, 1)),
           np.empty((1, 1, 1)), np.empty((1, 1, 1)))
