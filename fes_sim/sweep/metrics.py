"""Sweep metrics: one number per case, a reduction of one signal of the run.

A metric names a signal, the joint or muscle it belongs to, and a reduction
over every sample of the run (the n_steps + 1 exchange-step boundaries of
:class:`fes_sim.sim.engine.Result`, t = 0 included)::

    peak_torque: {signal: torque, joint: right_knee, reduce: min}
    final_fatigue: {signal: fatigue, muscle: right_vasti, reduce: last}

Joint signals: ``angle`` (rad), ``velocity`` (rad/s), ``torque`` (N m, the
muscle torque). Muscle signals: the published ones (``force`` N, ``fatigue``
1, ``u``, ``alpha``, ``k_c``, ``f_c``, ``eps_c``, ``eps``, ``length``:
:data:`fes_sim.muscle.models.SIGNAL_MEANING`), the stimulation held on the
channel (``pulse_width`` s, ``intensity`` A, ``frequency`` Hz) and the own
states of the muscle's model family (``phi`` of DEMAR, ``c_n``, ``km``, ... of
the Ding families: docs/models.md). A ride's signals (a scenario with a
``cycling`` block, :class:`fes_sim.sim.cycling.RideResult`) take neither
joint nor muscle: ``cadence`` (rpm), ``power`` (W, the muscles'),
``crank_torque`` (N m, the muscles'), ``load_torque`` (N m, the load's or
the motor's) and ``distance`` (m)::

    mean_power: {signal: power, reduce: mean}
"""

from dataclasses import dataclass
import math
from typing import Any, Callable, Mapping, Optional, Sequence

import numpy as np

from fes_sim.body.urdf import JOINT_NAMES
from fes_sim.keys import refuse_unknown, suggestion
from fes_sim.muscle import kernel
from fes_sim.muscle.models import SIGNAL_MEANING

JOINT_SIGNALS = ('angle', 'velocity', 'torque')
# Result.muscle's signals (the published MuscleStates fields and fatigue), the same per family.
MUSCLE_SIGNALS = tuple(SIGNAL_MEANING['demar'])
STIMULATION_SIGNALS = ('pulse_width', 'intensity', 'frequency')
METRIC_KEYS = ('signal', 'joint', 'muscle', 'reduce')
# A ride's signals: the RideResult attribute of each.
RIDE_SIGNALS = {'cadence': 'cadence_rpm', 'power': 'power_w',
                'crank_torque': 'crank_torque_muscles', 'load_torque': 'crank_torque_load',
                'distance': 'distance_m'}


def _rms(x: np.ndarray) -> float:
    return math.sqrt(float(np.mean(np.square(x))))


REDUCTIONS: dict[str, Callable[[np.ndarray], float]] = {
    'min': lambda x: float(np.min(x)),
    'max': lambda x: float(np.max(x)),
    'mean': lambda x: float(np.mean(x)),
    'last': lambda x: float(x[-1]),
    'rms': _rms,
    'peak_to_peak': lambda x: float(np.max(x) - np.min(x)),
}


@dataclass(frozen=True)
class Metric:
    """One column of a sweep's results: ``reduce`` of ``signal`` of a joint or a muscle."""

    name: str
    signal: str
    reduce: str
    joint: Optional[str] = None
    muscle: Optional[str] = None

    def of(self, result: Any) -> float:
        """Return the metric of one run (a :class:`fes_sim.sim.engine.Result`)."""
        return REDUCTIONS[self.reduce](samples(result, self))


def samples(result: Any, metric: Metric) -> np.ndarray:
    """Return the signal ``metric`` reduces, every sample of ``result`` (ValueError if absent)."""
    if metric.signal in RIDE_SIGNALS and metric.joint is None and metric.muscle is None:
        if not hasattr(result, RIDE_SIGNALS[metric.signal]):
            raise ValueError(f'metric {metric.name}: {metric.signal!r} is a signal of a ride; '
                             f'this scenario has no cycling block')
        return getattr(result, RIDE_SIGNALS[metric.signal])
    if metric.joint is not None:
        column = result.joint_names.index(metric.joint)
        table = {'angle': result.position, 'velocity': result.velocity,
                 'torque': result.effort}[metric.signal]
        return table[:, column]
    muscle = metric.muscle
    if metric.signal in result.muscle:
        return result.signal(muscle, metric.signal)
    if metric.signal in result.stimulation:
        return result.stimulation[metric.signal][:, result.muscle_names.index(muscle)]
    return result.model_state(muscle, metric.signal)[0]


def muscle_signals(families: Sequence[Any]) -> list[str]:
    """Return every signal a muscle of ``families`` has (published, stimulation, own states)."""
    own = [name for family in families for name, _, _ in kernel.model_states(family)]
    return list(dict.fromkeys([*MUSCLE_SIGNALS, *STIMULATION_SIGNALS, *own]))


def from_mapping(name: str, data: Any, muscle_families: Mapping[str, Sequence[Any]]
                 ) -> Metric:
    """Read one metric of a sweep file; ValueError names the bad key.

    muscle_families: each scenario muscle's model families (more than one if
    the sweep changes its ``model``), for the names of its own states.
    """
    where = f'sweep.metrics.{name}'
    if not isinstance(data, Mapping):
        raise ValueError(f'{where}: must be a mapping {{signal, joint or muscle, reduce}}, '
                         f'got {data!r}')
    refuse_unknown(where, data, METRIC_KEYS)
    for key in ('signal', 'reduce'):
        if not isinstance(data.get(key), str):
            raise ValueError(f'{where}.{key}: missing or not a name, got {data.get(key)!r}')
    signal, reduce = data['signal'], data['reduce']
    if reduce not in REDUCTIONS:
        raise ValueError(f'{where}.reduce: {reduce!r} unknown{suggestion(reduce, REDUCTIONS)};'
                         f' one of {", ".join(REDUCTIONS)}')
    joint, muscle = data.get('joint'), data.get('muscle')
    if signal in RIDE_SIGNALS:
        if joint is not None or muscle is not None:
            raise ValueError(f'{where}: signal {signal!r} is a signal of a ride: give '
                             f'neither joint nor muscle')
        return Metric(name, signal, reduce)
    if signal in JOINT_SIGNALS:
        if muscle is not None or joint is None:
            raise ValueError(f'{where}: signal {signal!r} is a joint signal: give joint, '
                             f'not muscle')
        if joint not in JOINT_NAMES:
            raise ValueError(f'{where}.joint: {joint!r} unknown'
                             f'{suggestion(str(joint), JOINT_NAMES)}')
        return Metric(name, signal, reduce, joint=joint)
    if joint is not None or muscle is None:
        raise ValueError(f'{where}: signal {signal!r} is not a joint signal '
                         f'({", ".join(JOINT_SIGNALS)}): give muscle, not joint')
    if muscle not in muscle_families:
        raise ValueError(f'{where}.muscle: {muscle!r} is not a scenario muscle'
                         f'{suggestion(str(muscle), list(muscle_families))}; muscles: '
                         f'{", ".join(muscle_families)}')
    known = muscle_signals(muscle_families[muscle])
    if signal not in known:
        raise ValueError(f'{where}.signal: {muscle} has no signal {signal!r}'
                         f'{suggestion(signal, known + list(JOINT_SIGNALS))}; its signals: '
                         f'{", ".join(known)}; joint signals: {", ".join(JOINT_SIGNALS)}')
    return Metric(name, signal, reduce, muscle=muscle)
