"""Stimulation protocols: what the internal stimulator sends, as setting events.

A protocol is a list of blocks (swing-up alternation, a train, repeated trains,
twitches, ramps; and ``crank_angle``, which sets no timed event: its
windows follow the crank, :mod:`fes_sim.stimulation.crank_angle`).
Each block expands to :class:`Setting` events: from ``time`` on, ``channel``
gets (pulse width s, intensity A, frequency Hz); a setting holds until the
next one for that channel, exactly like a ``fes_sim_msgs/Stimulation``
message. Settings take effect at the first exchange-step boundary at or after
their time (:meth:`Schedule.due`).
"""

from dataclasses import dataclass
import math
from typing import Any, Iterable, Mapping, Sequence

from fes_sim.keys import typed_block
from fes_sim.stimulation.crank_angle import BLOCK_KEYS as CRANK_ANGLE_KEYS

# Times (s) within this of a step boundary count as on it.
TIME_TOL = 1e-9


@dataclass(frozen=True, order=True)
class Setting:
    """One channel's stimulation from ``time`` (s) on; frequency 0 = off."""

    time: float
    seq: int              # tie-break at equal times: the later-written setting wins
    channel: str
    pulse_width: float    # s
    intensity: float      # A
    frequency: float      # Hz


# (time s, channel, pulse width s, intensity A, frequency Hz)
_Item = tuple[float, str, float, float, float]


def _number(block: Mapping[str, Any], key: str, where: str, default: 'float | None' = None,
            minimum: float = 0.0) -> float:
    if key not in block:
        if default is None:
            raise ValueError(f'{where}: missing key {key!r}')
        return default
    value = block[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value):
        raise ValueError(f'{where}.{key}: must be a finite number, got {value!r}')
    if value < minimum:
        raise ValueError(f'{where}.{key}: must be >= {minimum:g}, got {value!r}')
    return float(value)


def _channels(block: Mapping[str, Any], key: str, where: str) -> list[str]:
    value = block.get(key)
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value or \
            not all(isinstance(v, str) and v for v in value):
        raise ValueError(f'{where}.{key}: must be a channel name or a non-empty list of '
                         f'names, got {value!r}')
    return list(value)


_BLOCK_KEYS = {
    'alternating': {'type', 'first', 'second', 'burst', 'start', 'stop', 'pulse_width',
                    'intensity', 'frequency'},
    'train': {'type', 'channels', 'start', 'duration', 'pulse_width', 'intensity',
              'frequency'},
    'trains': {'type', 'channels', 'start', 'pulses_per_train', 'pulse_interval',
               'train_period', 'count', 'pulse_width', 'intensity'},
    'twitch': {'type', 'channels', 'time', 'pulse_width', 'intensity'},
    'ramp': {'type', 'channels', 'start', 'duration', 'pulse_width_start', 'pulse_width_end',
             'intensity', 'frequency', 'update'},
    'crank_angle': CRANK_ANGLE_KEYS,
}


def expand(blocks: Sequence[Mapping[str, Any]], where: str = 'stimulation') -> list[Setting]:
    """Expand protocol blocks into setting events, sorted by time; ValueError names the bad key."""
    if not isinstance(blocks, list):
        raise ValueError(f'{where}: must be a list of protocol blocks, got {blocks!r}')
    events: list[Setting] = []
    for n, block in enumerate(blocks):
        here = f'{where}[{n}]'
        kind = typed_block(here, block, _BLOCK_KEYS, 'block')
        for item in _EXPANDERS[kind](block, here):
            events.append(Setting(item[0], len(events), *item[1:]))
    return sorted(events)


def _pulse(block: Mapping[str, Any], here: str) -> tuple[float, float]:
    return _number(block, 'pulse_width', here), _number(block, 'intensity', here)


def _alternating(block: Mapping[str, Any], here: str) -> Iterable[_Item]:
    """Expand the seed's swing-up: ``first`` then ``second`` for ``burst`` s each, repeated."""
    first, second = _channels(block, 'first', here), _channels(block, 'second', here)
    burst = _number(block, 'burst', here, 0.030)     # s, 30 ms [seed, results section]
    if burst <= 0.0:
        raise ValueError(f'{here}.burst: must be > 0, got {burst!r}')
    start = _number(block, 'start', here, 0.0)
    stop = _number(block, 'stop', here)
    if stop <= start:
        raise ValueError(f'{here}.stop: must be after start ({start:g} s), got {stop!r}')
    pw, amp = _pulse(block, here)
    freq = _number(block, 'frequency', here)
    k = 0
    while start + k * burst < stop - TIME_TOL:
        t = start + k * burst
        on, off = (first, second) if k % 2 == 0 else (second, first)
        for ch in off:
            yield (t, ch, 0.0, 0.0, 0.0)
        for ch in on:
            yield (t, ch, pw, amp, freq)
        k += 1
    for ch in first + second:
        yield (stop, ch, 0.0, 0.0, 0.0)


def _train(block: Mapping[str, Any], here: str) -> Iterable[_Item]:
    channels = _channels(block, 'channels', here)
    start = _number(block, 'start', here, 0.0)
    duration = _number(block, 'duration', here)
    pw, amp = _pulse(block, here)
    freq = _number(block, 'frequency', here)
    for ch in channels:
        yield (start, ch, pw, amp, freq)
        yield (start + duration, ch, 0.0, 0.0, 0.0)


def _count(block: Mapping[str, Any], key: str, where: str) -> int:
    if key not in block:
        raise ValueError(f'{where}: missing key {key!r}')
    value = block[key]
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f'{where}.{key}: must be a whole number >= 1, got {value!r}')
    return value


def _trains(block: Mapping[str, Any], here: str) -> Iterable[_Item]:
    """Expand repeated trains (e.g. Bickel 2004's fatigue protocol).

    ``count`` trains of ``pulses_per_train`` pulses ``pulse_interval`` s apart,
    one train every ``train_period`` s from ``start``. Each train is a setting at
    frequency 1/pulse_interval, switched off half an interval after its last pulse.
    """
    channels = _channels(block, 'channels', here)
    start = _number(block, 'start', here, 0.0)
    pulses = _count(block, 'pulses_per_train', here)
    interval = _number(block, 'pulse_interval', here)
    period = _number(block, 'train_period', here)
    count = _count(block, 'count', here)
    pw, amp = _pulse(block, here)
    if interval <= 0.0:
        raise ValueError(f'{here}.pulse_interval: must be > 0 s, got {interval!r}')
    on_time = (pulses - 0.5) * interval
    if period <= on_time:
        raise ValueError(f'{here}.train_period: must be longer than a train, '
                         f'{on_time:g} s, got {period!r} s')
    for k in range(count):
        t = start + k * period
        for ch in channels:
            yield (t, ch, pw, amp, 1.0 / interval)
            yield (t + on_time, ch, 0.0, 0.0, 0.0)


# A twitch is a train switched off before its second pulse.
_TWITCH_FREQUENCY = 10.0    # Hz, any value whose period exceeds the off delay


def _twitch(block: Mapping[str, Any], here: str) -> Iterable[_Item]:
    channels = _channels(block, 'channels', here)
    t = _number(block, 'time', here)
    pw, amp = _pulse(block, here)
    for ch in channels:
        yield (t, ch, pw, amp, _TWITCH_FREQUENCY)
        yield (t + 0.5 / _TWITCH_FREQUENCY, ch, 0.0, 0.0, 0.0)


def _ramp(block: Mapping[str, Any], here: str) -> Iterable[_Item]:
    """Pulse width ramped linearly, updated every ``update`` s (default 10 ms)."""
    channels = _channels(block, 'channels', here)
    start = _number(block, 'start', here, 0.0)
    duration = _number(block, 'duration', here)
    pw0 = _number(block, 'pulse_width_start', here)
    pw1 = _number(block, 'pulse_width_end', here)
    amp = _number(block, 'intensity', here)
    freq = _number(block, 'frequency', here)
    update = _number(block, 'update', here, 0.010)
    if update <= 0.0 or duration <= 0.0:
        raise ValueError(f'{here}: duration and update must be > 0')
    n = max(1, int(math.ceil(duration / update - TIME_TOL)))
    for ch in channels:
        for k in range(n):
            frac = k / max(n - 1, 1)
            yield (start + k * update, ch, pw0 + (pw1 - pw0) * frac, amp, freq)
        yield (start + duration, ch, 0.0, 0.0, 0.0)


def _crank_angle(block: Mapping[str, Any], here: str) -> Iterable[_Item]:
    """No timed event: the windows follow the crank (fes_sim.stimulation.crank_angle)."""
    return ()


_EXPANDERS = {'alternating': _alternating, 'train': _train, 'trains': _trains,
              'twitch': _twitch, 'ramp': _ramp, 'crank_angle': _crank_angle}


class Schedule:
    """Hands out the settings due at each exchange-step boundary, in order."""

    def __init__(self, events: Sequence[Setting]) -> None:
        self._events = sorted(events)
        self._next = 0

    def reset(self) -> None:
        self._next = 0

    @property
    def events(self) -> list[Setting]:
        """Every setting, in the order they apply."""
        return list(self._events)

    def due(self, t: float) -> list[Setting]:
        """Return the settings with time <= t (s) not handed out yet (latest per channel last)."""
        start = self._next
        while self._next < len(self._events) and self._events[self._next].time <= t + TIME_TOL:
            self._next += 1
        return self._events[start:self._next]

    def next_time(self) -> float:
        """Time (s) of the first setting not handed out yet; inf if none is left."""
        return self._events[self._next].time if self._next < len(self._events) else math.inf

    @property
    def channels(self) -> list[str]:
        return sorted({e.channel for e in self._events})


def latest_per_channel(settings: Iterable[Setting]) -> dict[str, Setting]:
    """Return the last setting of each channel among ``settings`` (in order)."""
    latest: dict[str, Setting] = {}
    for s in settings:
        latest[s.channel] = s
    return latest
