"""A muscle's voluntary drive: the scenario's ``voluntary`` block, its EMG file, its excitation.

In a scenario, a muscle's entry may hold (every key checked, its name in any error)::

    voluntary:
      file: voluntary_emg.csv   # beside the scenario or in config/; or `topic: NAME`
      signal: raw               # raw (V or mV, >= 1 kHz) | envelope (already 0..1)
      mvc: 0.35                 # raw only: the MVC envelope, in the file's unit
      emd_s: 0.04               # s, electromechanical delay  } fes_sim.muscle.emg.activation
      gamma1: -0.96             # 1                           } (defaults there)
      gamma2: -0.96             # 1                           }
      shape_a: -1.5             # 1, in (-3, 0]               }

The CSV has a header row: ``time`` (s, strictly increasing) and one column
per muscle, named after the muscle; one file may serve several muscles. Raw
EMG must be uniformly sampled at >= 1 kHz; its envelope is
:mod:`fes_sim.muscle.emg.envelope`'s, divided by ``mvc`` or, without it, by
the file's own maximal envelope (so its envelope peaks at 1; the value used
is :attr:`Voluntary.mvc`). An envelope column must lie in [0, 1] and takes no
``mvc``. ``topic`` names the EMG topic instead of a file (raw EMG from a
topic needs ``mvc``: a live signal has no known maximum). ``recording:
RUN.mcap`` with ``topic: NAME`` takes the EMG an earlier run recorded on that
topic (fes_sim_msgs/Emg) instead, read by the caller's ``read_recording``
(the scenario loader passes the recording reader's): its blocks of the muscle
go through the live topic's checks and filters
(:func:`fes_sim.muscle.emg.stream.recorded_excitation`), so the excitation
is the one the recorded run's muscles computed, and then behaves as a file's.

The excitation at the exchange step t_k is the latest envelope sample at or
before t_k (causal, as a live topic gives it), clipped to [0, 1]; before the
file's first and after its last sample it is 0 (no EMG, no drive).
"""

from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from fes_sim.files import config_dir
from fes_sim.keys import refuse_unknown
from fes_sim.muscle.emg.activation import activation_params, ActivationParams
from fes_sim.muscle.emg.envelope import check_rate, envelope

VOLUNTARY_KEYS = ('file', 'topic', 'recording', 'signal', 'mvc', 'emd_s', 'gamma1', 'gamma2',
                  'shape_a')
SIGNALS = ('envelope', 'raw')
# Relative spread of the sampling intervals a raw file may have (1) [chosen: 1 %,
# time stamps printed with a few digits].
UNIFORM_TOL = 0.01
# A file's sampling rate is known to this resolution (Hz) and rounded to it [chosen: times
# printed with a few digits give 1/median(interval) within about 1e-9 Hz of the
# amplifier's rate, 1999.9999999999 for 2000; rounded, the file's filters are an
# amplifier's at that rate, bit for bit (fes_sim.muscle.emg.stream)].
RATE_RESOLUTION_HZ = 1e-6
# Times closer than this are the same instant (s), as the stimulation schedule's.
TIME_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class Voluntary:
    """One muscle's validated voluntary drive.

    ``time`` (s) and ``excitation`` (1): the envelope over mvc at the file's
    samples (empty for a topic); ``rate_hz``: the raw file's sampling rate
    (0 for an envelope or a topic); ``mvc``: the divisor used (raw; None
    otherwise). From a recording: ``recording`` (its path) and
    ``recording_topic``, ``topic`` None (it acts as a file).
    """

    muscle: str
    signal: str
    activation: ActivationParams
    file: 'Path | None' = None
    topic: 'str | None' = None
    mvc: 'float | None' = None
    rate_hz: float = 0.0
    time: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    excitation: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    recording: 'Path | None' = None
    recording_topic: 'str | None' = None

    def excitation_at(self, t: Any) -> np.ndarray:
        """Excitation (1) at times t (s): the latest sample at or before each, 0 outside."""
        t = np.asarray(t, dtype=float)
        if self.time.size == 0:
            return np.zeros(t.shape)
        index = np.searchsorted(self.time, t + TIME_TOL, side='right') - 1
        inside = (index >= 0) & (t <= self.time[-1] + TIME_TOL)
        # A raw envelope over mvc may pass 1 (above MVC) or dip below 0 (filter ringing).
        e = np.clip(self.excitation[np.clip(index, 0, None)], 0.0, 1.0)
        return np.where(inside, e, 0.0)


def read_emg_csv(path: Path, where: str = 'emg') -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Return (time s, {column: samples}) of an EMG CSV; ValueError names the bad cell."""
    try:
        lines = path.read_text(encoding='utf-8').splitlines()
    except OSError as err:
        raise ValueError(f'{where}: cannot read {path}: {err.strerror}') from None
    rows = [line for line in lines if line.strip() and not line.lstrip().startswith('#')]
    if len(rows) < 2:
        raise ValueError(f'{where}: {path.name} needs a header row and at least one sample')
    header = [h.strip() for h in rows[0].split(',')]
    if header[0] != 'time':
        raise ValueError(f'{where}: {path.name} must start with a "time" column, '
                         f'got {header[0]!r}')
    if len(set(header)) != len(header):
        raise ValueError(f'{where}: {path.name} has a duplicated column in {header}')
    data = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:]):
        cells = row.split(',')
        if len(cells) != len(header):
            raise ValueError(f'{where}: {path.name} row {i + 1} has {len(cells)} cells for '
                             f'{len(header)} columns')
        try:
            data[i] = [float(c) for c in cells]
        except ValueError:
            raise ValueError(f'{where}: {path.name} row {i + 1} has a cell that is not a '
                             f'number: {row!r}') from None
    time = data[:, 0]
    bad = ~np.isfinite(data)
    if bad.any():
        i, j = (int(x[0]) for x in np.nonzero(bad))
        raise ValueError(f'{where}: {path.name} column {header[j]!r} row {i + 1} is '
                         f'{float(data[i, j])!r}; EMG samples must be finite')
    if time.size > 1 and not (np.diff(time) > 0.0).all():
        i = int(np.flatnonzero(np.diff(time) <= 0.0)[0])
        raise ValueError(f'{where}: {path.name} time must increase strictly; row {i + 2} '
                         f'({float(time[i + 1])!r} s) does not')
    return time, {name: data[:, j] for j, name in enumerate(header[1:], start=1)}


def sampling_rate(time: np.ndarray, where: str = 'emg') -> float:
    """Return the rate (Hz) of uniformly sampled times (s); ValueError if not uniform.

    1 / the median interval, rounded to :data:`RATE_RESOLUTION_HZ`.
    """
    if time.size < 2:
        raise ValueError(f'{where}: raw EMG needs at least two samples')
    steps = np.diff(time)
    period = float(np.median(steps))
    if np.max(np.abs(steps - period)) > UNIFORM_TOL * period:
        raise ValueError(f'{where}: raw EMG must be uniformly sampled; intervals range '
                         f'{steps.min():g}-{steps.max():g} s')
    return round(1.0 / period / RATE_RESOLUTION_HZ) * RATE_RESOLUTION_HZ


def _find(spec: str, base_dir: Path, where: str, key: str = 'file') -> Path:
    for candidate in (base_dir / spec, config_dir() / spec):
        if candidate.is_file():
            return candidate
    raise ValueError(f'{where}.{key}: {spec!r} not found beside the scenario or in '
                     f'{config_dir()}')


def from_mapping(data: Any, muscle: str, base_dir: 'str | Path | None' = None,
                 where: str = 'voluntary',
                 read_recording: 'Callable[[Path, str], list] | None' = None) -> Voluntary:
    """Validate a muscle's ``voluntary`` block (module docstring); ValueError names the key.

    read_recording(path, topic): the Emg messages of a recording's topic, as
    :meth:`fes_sim.recording.Recording.emg` gives them (for ``recording``).
    """
    if not isinstance(data, Mapping):
        raise ValueError(f'{where}: must be a mapping of {", ".join(VOLUNTARY_KEYS)}, '
                         f'got {data!r}')
    refuse_unknown(where, data, VOLUNTARY_KEYS)
    if 'recording' in data and 'topic' not in data:
        raise ValueError(f'{where}.recording: give the topic of its EMG too '
                         '(recording: RUN.mcap, topic: NAME)')
    if ('file' in data) == ('topic' in data):
        raise ValueError(f'{where}: give exactly one of file (a CSV) and topic (a ROS topic, '
                         'or the topic of a recording)')
    signal = data.get('signal')
    if signal not in SIGNALS:
        raise ValueError(f'{where}.signal: must be one of {", ".join(SIGNALS)}, '
                         f'got {signal!r}')
    mvc = data.get('mvc')
    if mvc is not None:
        if signal != 'raw':
            raise ValueError(f'{where}.mvc: only raw EMG is divided by an MVC value; an '
                             'envelope is already normalised')
        if isinstance(mvc, bool) or not isinstance(mvc, (int, float)) or \
                not math.isfinite(mvc) or mvc <= 0.0:
            raise ValueError(f'{where}.mvc: must be a positive number (in the raw EMG unit), '
                             f'got {mvc!r}')
        mvc = float(mvc)
    params = activation_params({k: v for k, v in data.items()
                                if k in ('emd_s', 'gamma1', 'gamma2', 'shape_a')}, where)
    if 'topic' in data:
        topic = data['topic']
        if not isinstance(topic, str) or not topic or topic.startswith('/') or ' ' in topic:
            raise ValueError(f'{where}.topic: must be a relative ROS topic name, '
                             f'got {topic!r}')
        if 'recording' in data:
            return _from_recording(data['recording'], topic, muscle, signal, mvc, params,
                                   Path(base_dir) if base_dir is not None else config_dir(),
                                   where, read_recording)
        if signal == 'raw' and mvc is None:
            raise ValueError(f'{where}.mvc: raw EMG from a topic needs mvc (a live signal '
                             'has no known maximum)')
        return Voluntary(muscle, signal, params, topic=topic, mvc=mvc)
    spec = data['file']
    if not isinstance(spec, str) or not spec:
        raise ValueError(f'{where}.file: must be a file name, got {spec!r}')
    path = _find(spec, Path(base_dir) if base_dir is not None else config_dir(), where)
    time, columns = read_emg_csv(path, f'{where}.file')
    if muscle not in columns:
        raise ValueError(f'{where}.file: {path.name} has no column {muscle!r} (columns are '
                         f'named after the muscles); its columns: {sorted(columns)}')
    samples = columns[muscle]
    if signal == 'envelope':
        bad = (samples < 0.0) | (samples > 1.0)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(f'{where}.file: {path.name} column {muscle!r} row {i + 1} is '
                             f'{float(samples[i])!r}; an envelope lies in [0, 1] (or give '
                             'signal: raw)')
        return Voluntary(muscle, signal, params, file=path, time=time, excitation=samples)
    rate = check_rate(sampling_rate(time, f'{where}.file'), f'{where}.file')
    excitation, used = envelope(samples, rate, mvc, f'{where}.file {path.name} {muscle!r}')
    return Voluntary(muscle, signal, params, file=path, mvc=used, rate_hz=rate, time=time,
                     excitation=excitation)


def _from_recording(spec: Any, topic: str, muscle: str, signal: str, mvc: 'float | None',
                    params: ActivationParams, base_dir: Path, where: str,
                    read_recording: 'Callable[[Path, str], list] | None') -> Voluntary:
    """Return the drive from the Emg topic of a recording (module docstring)."""
    from fes_sim.muscle.emg.stream import recorded_excitation
    if not isinstance(spec, str) or not spec:
        raise ValueError(f'{where}.recording: must be a file name (RUN.mcap), got {spec!r}')
    path = _find(spec, base_dir, where, 'recording')
    if read_recording is None:
        raise ValueError(f'{where}.recording: EMG from a recording needs the recording reader '
                         '(load the scenario with fes_sim.scenario.load)')
    try:
        messages = read_recording(path, topic)
    except ValueError as err:
        raise ValueError(f'{where}.recording: {path.name}: {err}') from None
    time, excitation, used, rate = recorded_excitation(messages, muscle, signal, mvc, topic,
                                                       f'{where}.recording {path.name}')
    return Voluntary(muscle, signal, params, mvc=used, rate_hz=rate, time=time,
                     excitation=excitation, recording=path, recording_topic=topic)


def excitations(drives: Sequence['Voluntary | None'], t: np.ndarray) -> np.ndarray:
    """Excitation (len(t), len(drives)) (1) at times t; 0 for muscles without a drive."""
    e = np.zeros((len(t), len(drives)))
    for m, drive in enumerate(drives):
        if drive is not None:
            e[:, m] = drive.excitation_at(t)
    return e
