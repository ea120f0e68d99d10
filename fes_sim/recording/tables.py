"""What the recording reader returns: topic infos, raw messages, decoded topics, tidy columns.

Plain frozen dataclasses of numpy arrays (no file access). Times are int64 ns;
``t`` is the header stamp in s (sim time), or the clock value of a Clock topic.
"""

from dataclasses import dataclass, field
from typing import Optional, Union

import numpy as np

from fes_sim.wire.fields import (CYCLING_MUSCLE_SIGNAL, CYCLING_SCALARS, JOINT_SIGNALS,
                                 model_state_label, MUSCLE_SIGNALS,
                                 split_model_state_label, STIMULATION_SIGNALS)

# The message types the reader decodes into the result types below.
JOINT_STATE = 'sensor_msgs/msg/JointState'
MUSCLE_STATES = 'fes_sim_msgs/msg/MuscleStates'
STIMULATION = 'fes_sim_msgs/msg/Stimulation'
CLOCK = 'rosgraph_msgs/msg/Clock'
WRENCH_STAMPED = 'geometry_msgs/msg/WrenchStamped'
CYCLING = 'fes_sim_msgs/msg/Cycling'


@dataclass(frozen=True)
class Attachment:
    """A file attached to the recording (e.g. ``scenario.yaml``)."""

    name: str
    media_type: str
    data: bytes
    log_time_ns: int
    create_time_ns: int


@dataclass(frozen=True)
class TopicInfo:
    """One topic (MCAP channel) of a recording.

    count: messages read (up to the last complete chunk of a cut file).
    start_ns / end_ns: log time of its first and last message (None if none).
    """

    name: str
    type: str  # noqa: A003 (the schema field and public API name)
    count: int
    channel_id: int
    message_encoding: str
    schema_encoding: str
    schema_text: str
    offered_qos_profiles: str
    type_hash: str
    start_ns: Optional[int]
    end_ns: Optional[int]

    @property
    def rate_hz(self) -> float:
        """Mean message rate (Hz) over its log-time span; 0 with fewer than two messages."""
        if self.count < 2 or self.start_ns is None or self.end_ns == self.start_ns:
            return 0.0
        return (self.count - 1) / ((self.end_ns - self.start_ns) * 1e-9)


@dataclass(frozen=True)
class RawMessage:
    """One message of any type: its topic, times (ns) and payload (CDR bytes)."""

    topic: str
    log_time_ns: int
    publish_time_ns: int
    payload: bytes


@dataclass(frozen=True)
class RawMessages:
    """Payloads (CDR bytes) of one topic with their times (ns)."""

    topic: str
    log_time_ns: np.ndarray
    publish_time_ns: np.ndarray
    payloads: list


class _Timed:
    """Per-message time of a decoded topic: the field ``_time_field`` (ns), ``t`` (s)."""

    _time_field = 'stamp_ns'

    @property
    def t(self) -> np.ndarray:
        """Header stamp (Clock: clock value) (s), (n_msgs,) float64."""
        return getattr(self, self._time_field) * 1e-9

    def __len__(self) -> int:
        return int(getattr(self, self._time_field).shape[0])


@dataclass(frozen=True)
class _Columns(_Timed):
    """A decoded topic with one column per name (``names``): JointState, MuscleStates.

    stamp_ns: header stamp (ns, sim time); log_time_ns / publish_time_ns:
    receive and send time (ns).
    """

    topic: str
    names: tuple
    frame_id: str
    stamp_ns: np.ndarray
    log_time_ns: np.ndarray
    publish_time_ns: np.ndarray
    _noun = 'name'

    def index(self, name: str) -> int:
        """Column of ``name``; ValueError naming the topic's names otherwise."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f'{self.topic}: no {self._noun} {name!r}; {self._noun}s: '
                             f'{list(self.names)}') from None


@dataclass(frozen=True)
class JointStates(_Columns):
    """A ``sensor_msgs/msg/JointState`` topic; one row per message, one column per joint.

    stamp_ns: header stamp (ns, sim time); log_time_ns / publish_time_ns:
    receive and send time (ns). position (rad), velocity (rad/s), effort
    (N m): (n_msgs, n_joints) float64, NaN where a message left the array empty
    or did not name that joint (columns: every name of any message).
    """

    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    _noun = 'joint'


@dataclass(frozen=True)
class MuscleStates(_Columns):
    """A ``fes_sim_msgs/msg/MuscleStates`` topic; (n_msgs, n_muscles) float64 per signal.

    u (1/s), alpha (1), k_c (N/m), f_c (N), eps_c (1), eps (1), length (m),
    force (N), fatigue (1), activation (1), as in the message definition; times as in
    :class:`JointStates`. A run with several muscle nodes has one message per
    node and step, each naming its own muscles: the other columns of its row
    are NaN.

    The families' own states: state_names ("muscle/state" each), state_units,
    state_values (n_msgs, n_states) float64 (NaN where a message does not have
    the state); :meth:`model_state` picks one. A recording made before
    MuscleStates had these fields has none of them, and fatigue all 1 (no
    model had fatigue then): ``fatigue_recorded`` is False. One made before
    MuscleStates had the voluntary activation has it all 0 (``activation_recorded``
    False).
    """

    u: np.ndarray
    alpha: np.ndarray
    k_c: np.ndarray
    f_c: np.ndarray
    eps_c: np.ndarray
    eps: np.ndarray
    length: np.ndarray
    force: np.ndarray
    fatigue: np.ndarray
    activation: np.ndarray
    state_names: tuple = ()
    state_units: tuple = ()
    state_values: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    fatigue_recorded: bool = True
    activation_recorded: bool = True
    _noun = 'muscle'

    def model_state(self, muscle: str, state: str) -> tuple[np.ndarray, str]:
        """(values (n_msgs,), unit) of ``muscle``'s own state ``state`` (e.g. c_n, phi).

        KeyError naming the states the muscle has (none in a recording made before
        MuscleStates had them).
        """
        label = model_state_label(muscle, state)
        if label not in self.state_names:
            own = [split_model_state_label(n)[1] for n in self.state_names
                   if split_model_state_label(n)[0] == muscle]
            raise KeyError(f'{self.topic}: muscle {muscle!r} has no recorded state {state!r}; '
                           f'its states: {own or "none recorded"}')
        j = self.state_names.index(label)
        return self.state_values[:, j], self.state_units[j]

    def signal(self, key: str) -> np.ndarray:
        """Signal ``key`` (one of MUSCLE_SIGNALS), (n_msgs, n_muscles)."""
        if key not in MUSCLE_SIGNALS:
            raise ValueError(f'{self.topic}: no muscle signal {key!r}; signals: '
                             f'{list(MUSCLE_SIGNALS)}')
        return getattr(self, key)


@dataclass(frozen=True)
class Stimulation(_Timed):
    """A ``fes_sim_msgs/msg/Stimulation`` topic: a variable set of channels per message.

    channels[i], pulse_width[i] (s), intensity[i] (A), frequency[i] (Hz):
    the channels named by message i and their settings, as sent: a message
    whose arrays do not have one value per channel (which the muscles reject
    whole) is kept as it is.
    """

    topic: str
    stamp_ns: np.ndarray
    log_time_ns: np.ndarray
    publish_time_ns: np.ndarray
    channels: tuple
    pulse_width: tuple
    intensity: tuple
    frequency: tuple

    def table(self) -> dict:
        """Tidy long table, one row per (message, channel): column name -> (n_rows,) array.

        Columns: message (index), t (s), log_time_ns, publish_time_ns, channel,
        pulse_width (s), intensity (A), frequency (Hz). A message naming no
        channel (every setting unchanged) is one row with channel '' and NaN
        settings, so that every message is in the table; a setting missing for
        a channel (arrays shorter than the channels) is NaN, and values beyond
        the channels are left out.
        """
        counts = np.array([max(len(c), 1) for c in self.channels], dtype=np.int64)
        message = np.repeat(np.arange(len(self), dtype=np.int64), counts)

        def flat(values: tuple) -> np.ndarray:
            parts = [np.full(n, np.nan) for n in counts]
            for part, v, names in zip(parts, values, self.channels):
                m = min(len(v), len(names))
                part[:m] = v[:m]
            return (np.concatenate(parts) if parts else np.empty(0)).astype(np.float64)
        return {
            'message': message,
            't': self.t[message],
            'log_time_ns': self.log_time_ns[message],
            'publish_time_ns': self.publish_time_ns[message],
            'channel': np.array([c for names in self.channels for c in (names or ('',))],
                                dtype=object),
            'pulse_width': flat(self.pulse_width),
            'intensity': flat(self.intensity),
            'frequency': flat(self.frequency),
        }

    def held(self, channel: str, t: np.ndarray, key: str = 'frequency') -> np.ndarray:
        """Return setting ``key`` of ``channel`` in force at times ``t`` (s); 0 before the first.

        A setting holds from the log time of its message (the simulated time at
        which it reached the run: its stamp from a lockstep source, its arrival
        from a free-running one, whatever that stamped) until the next message
        naming the channel. A message whose arrays do not have one value per
        channel changes nothing (the muscles reject it whole).
        """
        if key not in STIMULATION_SIGNALS:
            raise ValueError(f'{self.topic}: no stimulation setting {key!r}; settings: '
                             f'{list(STIMULATION_SIGNALS)}')
        values = getattr(self, key)
        times, settings = [], []
        for i, names in enumerate(self.channels):
            if not len(self.pulse_width[i]) == len(self.intensity[i]) == \
                    len(self.frequency[i]) == len(names):
                continue
            for j, name in enumerate(names):
                if name == channel:
                    times.append(self.log_time_ns[i] * 1e-9)
                    settings.append(values[i][j])
        t = np.asarray(t, dtype=np.float64)
        if not times:
            return np.zeros_like(t)
        order = np.argsort(np.asarray(times), kind='stable')
        times_sorted = np.asarray(times)[order]
        settings_sorted = np.asarray(settings)[order]
        pos = np.searchsorted(times_sorted, t, side='right') - 1
        return np.where(pos >= 0, settings_sorted[np.clip(pos, 0, None)], 0.0)


@dataclass(frozen=True)
class Clock(_Timed):
    """A ``rosgraph_msgs/msg/Clock`` topic: clock_ns (ns, sim time) per message."""

    topic: str
    clock_ns: np.ndarray
    log_time_ns: np.ndarray
    publish_time_ns: np.ndarray
    _time_field = 'clock_ns'


@dataclass(frozen=True)
class Wrenches(_Timed):
    """A ``geometry_msgs/msg/WrenchStamped`` topic (e.g. a foot's contact wrench).

    frame_id: that of the first message (the frame whose axes and origin the
    wrench is in, e.g. ``right_foot``); force (N) and torque (N m): (n_msgs,
    3) float64, x y z; times as in :class:`JointStates`.
    """

    topic: str
    frame_id: str
    stamp_ns: np.ndarray
    log_time_ns: np.ndarray
    publish_time_ns: np.ndarray
    force: np.ndarray
    torque: np.ndarray


@dataclass(frozen=True)
class Cycling(_Columns):
    """A ``fes_sim_msgs/msg/Cycling`` topic (a ride); one row per message.

    crank_angle (rad, unwrapped), cadence (rpm), muscle_torque and
    load_torque (N m), power (W), distance (m): (n_msgs,) float64;
    crank_torque (N m): (n_msgs, n_muscles), each muscle's share of
    muscle_torque (columns: ``names``); times as in :class:`JointStates`.
    """

    crank_angle: np.ndarray
    cadence: np.ndarray
    muscle_torque: np.ndarray
    load_torque: np.ndarray
    power: np.ndarray
    distance: np.ndarray
    crank_torque: np.ndarray
    _noun = 'muscle'


Decoded = Union[JointStates, MuscleStates, Stimulation, Clock, Wrenches, Cycling]


def table_columns(value: Decoded) -> dict:
    """Tidy columns (name -> (n_rows,) array) of one decoded topic; see Recording.columns."""
    times = {'log_time_ns': value.log_time_ns, 'publish_time_ns': value.publish_time_ns}
    if isinstance(value, Stimulation):
        return value.table()
    columns = {'t': value.t, **times}
    if isinstance(value, JointStates):
        for signal in JOINT_SIGNALS:
            data = getattr(value, signal)
            for j, joint in enumerate(value.names):
                columns[f'{signal}.{joint}'] = data[:, j]
    elif isinstance(value, Wrenches):
        for part in ('force', 'torque'):
            data = getattr(value, part)
            for j, axis in enumerate('xyz'):
                columns[f'{part}.{axis}'] = data[:, j]
    elif isinstance(value, Cycling):
        for name in CYCLING_SCALARS:
            columns[name] = getattr(value, name)
        for j, muscle in enumerate(value.names):
            columns[f'{CYCLING_MUSCLE_SIGNAL}.{muscle}'] = value.crank_torque[:, j]
    elif isinstance(value, MuscleStates):
        for signal in MUSCLE_SIGNALS:
            data = getattr(value, signal)
            for j, muscle in enumerate(value.names):
                columns[f'{signal}.{muscle}'] = data[:, j]
        for j, (label, unit) in enumerate(zip(value.state_names, value.state_units)):
            columns[f'{label} [{unit}]'] = value.state_values[:, j]
    return columns


def require_pandas():
    """Import pandas, or raise ImportError saying how to install it."""
    try:
        import pandas
    except ImportError:
        raise ImportError('pandas is not installed: DataFrames and CSV/Parquet export need it '
                          '(.venv/bin/pip install pandas pyarrow); the numpy API '
                          '(Recording.joint_states() etc.) works without it') from None
    return pandas
