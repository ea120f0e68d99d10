"""Raw EMG arriving in blocks (an amplifier's topic): checked, filtered, held as excitation.

An EMG amplifier's driver publishes ``fes_sim_msgs/Emg`` (msg_defs/msg/Emg.msg):
per message, for each muscle named, one block of ``samples_per_muscle``
consecutive raw samples at ``sampling_rate`` Hz, the first at ``header.stamp``
and numbered ``first_sample`` since the amplifier's first. :class:`EmgStreams`
takes such blocks for the muscles whose voluntary drive names that topic
(``voluntary: {topic: NAME}``), filters each muscle's samples through the very
pipeline of an EMG file (:class:`fes_sim.muscle.emg.envelope.EnvelopeFilter`,
its sosfilt state kept from block to block, so blocks give the numbers of the
whole signal at once) and divides by the drive's ``mvc``. The excitation at an
exchange step t_k is, as for a file, the latest envelope sample at or before
t_k, clipped to [0, 1]: the same samples over a topic and from a file give the
same excitation, bit for bit, once every sample up to t_k has arrived.

Sample times are the stamps: the run's simulated time, as a driver node with
``use_sim_time`` stamps them. A topic whose first block is stamped more than
:data:`ANCHOR_S` away from the muscles' time (an amplifier on the wall clock)
is anchored instead: its first block's first sample is at the muscles' time
when it arrived, and every later sample ``(first_sample - that block's) / rate``
after it (the stamps are then not used; the note says so once).

Free-running, like an outside Stimulation controller: the muscles never wait
for EMG, and the stale rule of free-running stimulation applies: when the
latest sample at or before t_k is more than ``timeout_s`` (the scenario's
``external.timeout``, 0 = never) older than t_k, the excitation is 0 (an
amplifier fallen silent drives nothing). Before the first sample it is 0.

A message is taken whole or rejected whole (:class:`EmgRejection`, counted in
:class:`EmgCounts`, nothing of it applied): arrays of the wrong length, a
non-finite sample, a sampling rate below 1 kHz (raw EMG; an envelope's
must be > 0) or other than the rate the topic started with, a muscle that is not driven
by this topic here, a muscle named twice, a block that does not continue the
previous one (``first_sample`` below the next expected index: repeated or out
of order). Taken, but counted: a gap (``first_sample`` beyond the next
expected index: samples lost on the way), and a late block (samples at or
before a step already made: those steps went without them).

Pure numerics, no rclpy.
"""

from dataclasses import dataclass, field
import enum
import math
from typing import Any, Mapping, Sequence

import numpy as np

from fes_sim.muscle.emg.activation import ActivationParams
from fes_sim.muscle.emg.envelope import check_rate, EnvelopeFilter, MIN_RATE_HZ
from fes_sim.muscle.emg.voluntary import TIME_TOL, Voluntary

# Sampling rates that differ by less than this are the same (relative) [chosen: a rate
# printed with 9 digits].
RATE_TOL = 1e-9
# A first block stamped further than this from the muscles' time (s) is not stamped with
# the run's simulated time: its topic is anchored at its arrival [chosen: an amplifier
# played ahead of a run keeps well under a second ahead; a wall-clock stamp is decades
# off].
ANCHOR_S = 10.0


class EmgRejection(enum.Enum):
    """Why an Emg message was rejected."""

    LENGTH_MISMATCH = 'length_mismatch'
    NON_FINITE = 'non_finite'
    SAMPLING_RATE = 'sampling_rate'
    UNKNOWN_MUSCLE = 'unknown_muscle'
    DUPLICATE_MUSCLE = 'duplicate_muscle'
    OUT_OF_ORDER = 'out_of_order'


@dataclass(frozen=True)
class EmgVerdict:
    """What became of one Emg message: taken (rejection None) or why not; notes if taken."""

    rejection: 'EmgRejection | None' = None
    reason: str = ''
    notes: tuple[str, ...] = ()

    @property
    def accepted(self) -> bool:
        return self.rejection is None


@dataclass
class EmgCounts:
    """Running totals of the EMG messages a muscle node received, for ``diagnostics``."""

    accepted: int = 0
    samples: int = 0
    gaps: int = 0
    late: int = 0
    rejected: dict[str, int] = field(default_factory=lambda: {r.value: 0 for r in EmgRejection})
    last_problem: str = ''

    def add(self, verdict: EmgVerdict, topic: str, sender: str = '') -> None:
        """Count one verdict of a message on ``topic`` from node ``sender``."""
        where = f'{topic}' + (f' from {sender!r}' if sender else '') + ': '
        if verdict.accepted:
            self.accepted += 1
            if verdict.notes:
                self.last_problem = where + verdict.notes[-1]
        else:
            self.rejected[verdict.rejection.value] += 1
            self.last_problem = where + 'rejected: ' + verdict.reason

    @property
    def total_rejected(self) -> int:
        return sum(self.rejected.values())

    def key_values(self) -> list[tuple[str, str]]:
        """(key, value) pairs as diagnostic_msgs/KeyValue carries them."""
        pairs = [('accepted', str(self.accepted)), ('samples', str(self.samples)),
                 ('gaps', str(self.gaps)), ('late', str(self.late)),
                 ('rejected', str(self.total_rejected))]
        pairs += [(f'rejected_{k}', str(v)) for k, v in self.rejected.items()]
        pairs.append(('last_problem', self.last_problem))
        return pairs


class _Channel:
    """One muscle's live EMG: its filter, the next sample index, the envelope kept."""

    def __init__(self, drive: Voluntary) -> None:
        self.drive = drive
        self.filter: 'EnvelopeFilter | None' = None
        self.next_sample: 'int | None' = None
        # Envelope blocks not yet passed: (sample times s, excitation 1) each.
        self.blocks: list[tuple[np.ndarray, np.ndarray]] = []

    def excitation_at(self, t: float, timeout_s: float) -> float:
        """Return the latest excitation at or before t (s) in [0, 1]; 0 if none or stale."""
        blocks = self.blocks
        # Blocks wholly before the block holding the latest sample <= t are done with.
        while len(blocks) > 1 and blocks[1][0][0] <= t + TIME_TOL:
            blocks.pop(0)
        if not blocks or blocks[0][0][0] > t + TIME_TOL:
            return 0.0
        times, values = blocks[0]
        i = int(np.searchsorted(times, t + TIME_TOL, side='right')) - 1
        if timeout_s > 0.0 and t - times[i] > timeout_s + TIME_TOL:
            return 0.0
        return float(min(max(values[i], 0.0), 1.0))


class EmgStreams:
    """The live EMG of every topic-driven muscle among ``drives`` (muscle name -> drive).

    timeout_s: the stale rule (module docstring; 0 = never stale).
    """

    def __init__(self, drives: Mapping[str, Voluntary], timeout_s: float = 0.0) -> None:
        if not (math.isfinite(timeout_s) and timeout_s >= 0.0):
            raise ValueError(f'emg: timeout must be >= 0 s, got {timeout_s!r}')
        self.timeout_s = float(timeout_s)
        self.channels = {m: _Channel(d) for m, d in drives.items() if d.topic is not None}
        self.topics = tuple(dict.fromkeys(d.drive.topic for d in self.channels.values()))
        self._rate: dict[str, float] = {}    # topic -> the rate it started with (Hz)
        # topic -> (time s, first_sample) of an anchored topic's first block, or None.
        self._anchor: dict[str, 'tuple[float, int] | None'] = {}
        self.counts = EmgCounts()

    def rate_of(self, topic: str) -> float:
        """Return the sampling rate (Hz) ``topic`` started with (0 before its first block)."""
        return self._rate.get(topic, 0.0)

    def muscles_of(self, topic: str) -> list[str]:
        """Return the muscles whose drive names ``topic``."""
        return [m for m, c in self.channels.items() if c.drive.topic == topic]

    def put(self, topic: str, stamp_s: float, names: Sequence[str], rate_hz: float,
            first_sample: int, samples_per_muscle: int, samples: Any, now_s: float = -math.inf,
            sender: str = '') -> EmgVerdict:
        """Check and take one Emg message on ``topic``; return (and count) its verdict.

        stamp_s: header.stamp (s); now_s: the time of the next step to make (s),
        for the late count. A rejected message changes nothing.
        """
        verdict, blocks = self._check(topic, stamp_s, names, rate_hz, first_sample,
                                      samples_per_muscle, samples)
        if verdict.accepted:
            notes = list(verdict.notes)
            n = int(samples_per_muscle)
            if topic not in self._anchor:
                far = math.isfinite(now_s) and abs(stamp_s - now_s) > ANCHOR_S
                self._anchor[topic] = (now_s, int(first_sample)) if far else None
                if far:
                    notes.append(f"stamps {stamp_s:.6g} s are not the run's time "
                                 f'({now_s:.6g} s): {topic} anchored at its arrival')
            anchor = self._anchor[topic]
            if anchor is None:
                times = stamp_s + np.arange(n) / float(rate_hz)
            else:
                times = anchor[0] + (int(first_sample) - anchor[1] + np.arange(n)) / \
                    float(rate_hz)
            for muscle, raw in blocks:
                channel = self.channels[muscle]
                if channel.drive.signal == 'envelope':
                    # Already the excitation (0..1): held as it comes, as from a file.
                    channel.next_sample = int(first_sample) + n
                    if n:
                        channel.blocks.append((times, np.array(raw)))
                    continue
                if channel.filter is None:
                    channel.filter = EnvelopeFilter(float(rate_hz), channel.drive.mvc or 1.0,
                                                    f'{topic} {muscle}')
                channel.next_sample = int(first_sample) + n
                if n:
                    channel.blocks.append((times, channel.filter.process(raw)))
            self._rate.setdefault(topic, float(rate_hz))
            self.counts.samples += n * len(blocks)
            if n and times[0] < now_s - TIME_TOL:
                self.counts.late += 1
                notes.append(f'late: samples from t = {times[0]:.6g} s arrived when the '
                             f'muscles were at t = {now_s:.6g} s')
            verdict = EmgVerdict(notes=tuple(notes))
        self.counts.add(verdict, topic, sender)
        return verdict

    def _check(self, topic: str, stamp_s: float, names: Sequence[str], rate_hz: float,
               first_sample: int, samples_per_muscle: int, samples: Any
               ) -> tuple[EmgVerdict, list]:
        def reject(kind: EmgRejection, reason: str) -> tuple[EmgVerdict, list]:
            return EmgVerdict(kind, reason), []
        names = list(names)
        n = int(samples_per_muscle)
        samples = np.asarray(samples, dtype=float).reshape(-1)
        if samples.size != n * len(names):
            return reject(EmgRejection.LENGTH_MISMATCH,
                          f'{samples.size} samples for {len(names)} muscles of '
                          f'samples_per_muscle {n} (expected {n * len(names)})')
        if not math.isfinite(stamp_s):
            return reject(EmgRejection.NON_FINITE, f'header.stamp is {stamp_s!r}')
        bad = ~np.isfinite(samples)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            return reject(EmgRejection.NON_FINITE,
                          f'samples: sample {i % n} of {names[i // n]!r} is '
                          f'{float(samples[i])!r}; EMG samples must be finite')
        expected = self._rate.get(topic)
        raw = any(c.drive.signal == 'raw' for m, c in self.channels.items()
                  if c.drive.topic == topic)
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            return reject(EmgRejection.SAMPLING_RATE,
                          f'sampling_rate {rate_hz!r} Hz: must be a positive number')
        if raw:
            try:
                check_rate(float(rate_hz), 'sampling_rate')
            except ValueError:
                return reject(EmgRejection.SAMPLING_RATE,
                              f'sampling_rate {rate_hz:g} Hz: raw EMG needs >= '
                              f'{MIN_RATE_HZ:g} Hz')
        if expected is not None and abs(rate_hz - expected) > RATE_TOL * expected:
            return reject(EmgRejection.SAMPLING_RATE,
                          f'sampling_rate {rate_hz:g} Hz, but {topic} runs at {expected:g} Hz '
                          '(the filters are designed for it)')
        if len(set(names)) != len(names):
            twice = next(m for m in names if names.count(m) > 1)
            return reject(EmgRejection.DUPLICATE_MUSCLE, f'name: {twice!r} is named twice')
        for muscle in names:
            channel = self.channels.get(muscle)
            if channel is None or channel.drive.topic != topic:
                return reject(EmgRejection.UNKNOWN_MUSCLE,
                              f'name: {muscle!r} is not a muscle the scenario drives by {topic}; '
                              f'driven: {self.muscles_of(topic)}')
        notes = []
        for muscle in names:
            following = self.channels[muscle].next_sample
            if following is not None and int(first_sample) < following:
                return reject(EmgRejection.OUT_OF_ORDER,
                              f'first_sample {int(first_sample)} of {muscle!r}: the previous '
                              f'block ended before sample {following} (a block repeated or '
                              'out of order)')
            if following is not None and int(first_sample) > following:
                self.counts.gaps += 1
                notes.append(f'gap: samples {following}-{int(first_sample) - 1} of '
                             f'{muscle!r} never arrived')
        blocks = [(m, samples[j * n:(j + 1) * n]) for j, m in enumerate(names)]
        return EmgVerdict(notes=tuple(notes)), blocks

    def excitation_at(self, muscle: str, t: float) -> float:
        """Return the excitation (1) of ``muscle`` at t (s) from what arrived (module doc)."""
        return self.channels[muscle].excitation_at(t, self.timeout_s)

    def reset(self) -> None:
        """Back to t_0: filters at rest, nothing kept (the counts stay)."""
        for channel in self.channels.values():
            channel.filter = None
            channel.next_sample = None
            channel.blocks = []
        self._rate = {}
        self._anchor = {}


def recorded_excitation(messages: Sequence[Mapping[str, Any]], muscle: str, signal: str,
                        mvc: 'float | None', topic: str, where: str
                        ) -> tuple[np.ndarray, np.ndarray, 'float | None', float]:
    """(sample times s, excitation 1, mvc used, rate Hz) of ``muscle`` in recorded Emg messages.

    messages: as :meth:`fes_sim.recording.Recording.emg` gives them, in the order
    recorded (a topic anchored live is anchored at each message's log time, the
    recorder's time of its arrival: close to, not always equal to, the muscles').
    Each message goes through the checks of a live topic as a whole (length,
    finite samples, duplicate names, rate, order of the muscle's blocks; one the
    muscles rejected live is rejected again and left out) and the muscle's
    blocks through its filters, with kept state: the excitation the recorded
    run's muscles computed. Raw EMG without ``mvc`` is divided by its own
    maximal envelope, as a file's. ValueError (naming ``where``) if no block of
    the muscle is left.
    """
    if signal not in ('raw', 'envelope'):
        raise ValueError(f'{where}: signal must be raw or envelope, got {signal!r}')
    drive = Voluntary(muscle, signal, ActivationParams(), topic=topic,
                      mvc=(mvc or 1.0) if signal == 'raw' else None)
    live = EmgStreams({muscle: drive})
    for msg in messages:
        names = list(msg['name'])
        n = int(msg['samples_per_muscle'])
        samples = np.asarray(msg['samples'], dtype=float)
        if muscle not in names:
            continue
        if samples.size != n * len(names) or len(set(names)) != len(names) or \
                not np.isfinite(samples).all():
            continue      # the whole message was rejected live
        j = names.index(muscle)
        live.put(topic, float(msg['stamp_s']), [muscle], float(msg['sampling_rate']),
                 int(msg['first_sample']), n, samples[j * n:(j + 1) * n],
                 float(msg.get('log_time_s', -math.inf)))
    blocks = live.channels[muscle].blocks
    if not blocks:
        raise ValueError(f'{where}: no EMG of {muscle!r} on {topic} (of {len(messages)} '
                         'messages)')
    time = np.concatenate([b[0] for b in blocks])
    excitation = np.concatenate([b[1] for b in blocks])
    used = mvc
    if signal == 'raw' and mvc is None:
        peak = float(excitation.max())
        if not peak > 0.0:
            raise ValueError(f'{where}: the EMG of {muscle!r} is flat (zero envelope); '
                             'give mvc')
        excitation, used = excitation / peak, peak
    if time.size > 1 and not (np.diff(time) > 0.0).all():
        raise ValueError(f'{where}: the samples of {muscle!r} do not follow each other in '
                         'time (stamps out of order)')
    return time, excitation, used, live.rate_of(topic)
