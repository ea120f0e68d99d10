"""Bulk decoding of a recorded topic into arrays, on the one CDR codec (:mod:`fes_sim.wire`).

A :class:`TopicDecoder` is fed the Message records of its topic block by
block (:meth:`TopicDecoder.feed`); messages sharing a layout (same length,
names and array sizes, :class:`fes_sim.wire.layout.MessageLayout`) are matched
and decoded with strided numpy copies, the others one by one
(:func:`fes_sim.wire.layout.decode_message`). :func:`assemble` turns a finished
decoder into the topic's result type (:mod:`fes_sim.recording.tables`).
"""

from dataclasses import dataclass
from typing import Optional, Union

import numpy as np

from fes_sim.recording.scan import gather, message_records
from fes_sim.recording.tables import (CLOCK, Clock, CYCLING, Cycling, Decoded, JOINT_STATE,
                                      JointStates,
                                      MUSCLE_STATES, MuscleStates, Stimulation,
                                      WRENCH_STAMPED, Wrenches)
from fes_sim.wire.fields import (CYCLING_MUSCLE_SIGNAL, CYCLING_SCALARS, MODEL_STATE_NAME,
                                 MODEL_STATE_UNIT, MODEL_STATE_VALUE,
                                 STIMULATION_SIGNALS)
from fes_sim.wire.layout import decode_message, layout_of
from fes_sim.wire.messages import (MESSAGE_FIELDS, MUSCLE_STATES_V1_FIELDS,
                                   MUSCLE_STATES_V2_FIELDS)
from fes_sim.wire.primitives import Fields, FLOAT64, FLOATS, INT32, STRING, STRINGS, UINT32

# The labelled float64[] fields of the decoded types: field -> (labels field, units field).
LABELLED = {MODEL_STATE_VALUE: (MODEL_STATE_NAME, MODEL_STATE_UNIT)}


def _schema_fields(schema_text: str) -> set:
    """Return the field names of a ros2msg schema's own message (before its dependencies)."""
    names = set()
    for line in schema_text.splitlines():
        if line.startswith('=='):
            break
        words = line.split('#', 1)[0].split()
        if len(words) >= 2 and '=' not in words[1]:
            names.add(words[1])
    return names


def fields_of(type_name: str, schema_text: str = '') -> Fields:
    """Return the field spec to decode a recorded topic of ``type_name`` with.

    A MuscleStates topic whose schema (the MCAP's ros2msg text) has no ``fatigue``
    field was recorded before MuscleStates had fatigue and the model states: it is
    decoded with that spec (:data:`fes_sim.wire.messages.MUSCLE_STATES_V1_FIELDS`); one
    with fatigue but no ``activation`` before MuscleStates had the activation
    (:data:`fes_sim.wire.messages.MUSCLE_STATES_V2_FIELDS`).
    """
    if type_name == MUSCLE_STATES and schema_text:
        names = _schema_fields(schema_text)
        if 'fatigue' not in names:
            return MUSCLE_STATES_V1_FIELDS
        if 'activation' not in names:
            return MUSCLE_STATES_V2_FIELDS
    return MESSAGE_FIELDS[type_name]


# Fewer rows than this in a group are decoded one by one (numpy's per-call
# cost is larger than the per-message decoder's below it).
_BULK_MIN_ROWS = 8
# Distinct layouts tried per length and chunk before the rest goes one by one.
_MAX_LAYOUTS = 8


@dataclass
class _Piece:
    """Messages of one layout: output rows, constant strings, decoded numbers."""

    rows: Union[slice, np.ndarray]
    strings: dict
    arrays: dict


def _rows(rows: np.ndarray) -> Union[slice, np.ndarray]:
    """Return a slice for consecutive increasing rows (cheaper to assign), else the rows."""
    if rows.size and rows[-1] - rows[0] + 1 == rows.size and np.all(np.diff(rows) == 1):
        return slice(int(rows[0]), int(rows[-1]) + 1)
    return rows


def _first_row(rows: Union[slice, np.ndarray]) -> int:
    return rows.start if isinstance(rows, slice) else int(rows.min())


def log_time_rank(log_times: np.ndarray) -> np.ndarray:
    """Output row of each message given in file order: log-time order, stable."""
    if log_times.size and np.any(np.diff(log_times) < 0):
        order = np.argsort(log_times, kind='stable')
        rank = np.empty(log_times.size, dtype=np.int64)
        rank[order] = np.arange(log_times.size)
        return rank
    return np.arange(log_times.size)


class TopicDecoder:
    """Decode one topic chunk by chunk into its output arrays; see the module docstring.

    rank: output row of each message in file order (:func:`log_time_rank`).
    names_field: for types with one name per column (JointState, MuscleStates),
    the field naming the columns; the float arrays go straight into
    (n_msgs, n_names) outputs, one per set of names, merged at the end. Otherwise
    (Stimulation) each layout's arrays are kept as pieces.
    """

    def __init__(self, topic: str, fields: Fields, rank: np.ndarray,
                 names_field: Optional[str], labelled: Optional[dict] = None) -> None:
        self.topic = topic
        self.fields = fields
        self.rank = rank
        self.names_field = names_field
        # float64[] field -> (its string[] labels field, its string[] units field): arrays
        # with one entry per label, not per name (MuscleStates' model states).
        present = {f for f, _ in fields}
        self.labelled = {f: pair for f, pair in (labelled or {}).items() if f in present}
        n = rank.size
        self.count = 0
        self.log_time = np.zeros(n, dtype=np.int64)
        self.publish_time = np.zeros(n, dtype=np.int64)
        self.scalars = {f: np.zeros(n, dtype=np.float64 if kind == FLOAT64 else np.int64)
                        for f, kind in fields if kind in (INT32, UINT32, FLOAT64)}
        self.all_floats = [f for f, kind in fields if kind == FLOATS]
        self.float_fields = [f for f in self.all_floats if f not in self.labelled]
        self.arrays: dict = {}           # names -> field -> (n, len(names)); then merged
        # labelled field -> labels ((label, unit) each) -> [(n, len(labels)), rows, first row]
        self.label_sets: dict = {f: {} for f in self.labelled}
        self.rows_of: dict = {}          # names -> (n,) bool, rows naming exactly those
        self.names: Optional[tuple] = None
        self.name_sets: dict = {}
        self.frame_id = ''
        self.frame_row = n
        self.pieces: list = []
        self.layouts: dict = {}

    def feed(self, buf: np.ndarray, offsets: np.ndarray, where: str) -> None:
        """Decode the Message records at ``offsets`` (sorted) of ``buf``."""
        n = offsets.shape[0]
        if n == 0:
            return
        if self.count + n > self.rank.size:
            raise ValueError(f'{where}: more {self.topic} messages than indexed')
        log_time, publish_time, starts, lengths = message_records(buf, offsets, where)
        index = np.arange(self.count, self.count + n)
        self.count += n
        out = _rows(self.rank[index])
        self.log_time[out] = log_time
        self.publish_time[out] = publish_time
        first = lengths[0]
        if np.all(lengths == first):
            groups = [(np.arange(n), int(first))]
        else:
            values, inverse = np.unique(lengths, return_inverse=True)
            groups = [(np.flatnonzero(inverse == k), int(v)) for k, v in enumerate(values)]
        for members, length in groups:
            rows = gather(buf, starts[members], length)
            self._decode_rows(rows, index[members], where)

    def _decode_rows(self, rows: np.ndarray, index: np.ndarray, where: str) -> None:
        length = rows.shape[1]
        known = self.layouts.setdefault(length, [])
        pending = np.arange(rows.shape[0])
        tried = 0
        while pending.size >= _BULK_MIN_ROWS and tried <= _MAX_LAYOUTS:
            subset = rows if pending.size == rows.shape[0] else rows[pending]
            for layout in known:
                ok = layout.match_rows(subset)
                if ok.any():
                    chosen = subset if ok.all() else subset[ok]
                    scalars, arrays = layout.decode_rows(chosen, copy=self.names_field is None)
                    self._emit(index[pending[ok]], layout.strings, scalars, arrays)
                    pending = pending[~ok]
                    if pending.size == 0:
                        return
                    subset = rows[pending]
            what = f'{where}: {self.topic} message {int(index[pending[0]])}'
            layout = layout_of(rows[pending[0]].tobytes(), self.fields, what)
            if layout is None:
                break           # big endian: decoded one by one
            known.append(layout)
            tried += 1
        for k in pending:
            what = f'{where}: {self.topic} message {int(index[k])}'
            values = decode_message(rows[k].tobytes(), self.fields, what)
            strings = {f: values[f] for f, kind in self.fields
                       if kind in (STRING, STRINGS)}
            scalars = {f: np.array([values[f]], dtype=self.scalars[f].dtype)
                       for f in self.scalars}
            arrays = {f: values[f].reshape(1, -1) for f in self.all_floats}
            self._emit(index[k:k + 1], strings, scalars, arrays)

    def _emit(self, index: np.ndarray, strings: dict, scalars: dict, arrays: dict) -> None:
        """Store decoded messages (file-order ``index``) at their output rows."""
        rows = _rows(self.rank[index])
        for f, values in scalars.items():
            self.scalars[f][rows] = values
        if self.names_field is None:
            self.pieces.append(_Piece(rows, strings, arrays))
            return
        names = tuple(strings[self.names_field])
        first = _first_row(rows)
        if first < self.name_sets.get(names, self.rank.size):
            self.name_sets[names] = first
        if first < self.frame_row:
            self.frame_row = first
            self.frame_id = strings.get('header.frame_id', '')
        if names not in self.arrays:
            # Every row of a lone name set is written exactly once (by this or a later
            # call); with several sets, rows() says which rows each set wrote.
            self.arrays[names] = {f: np.empty((self.rank.size, len(names)))
                                  for f in self.float_fields}
            self.rows_of[names] = np.zeros(self.rank.size, dtype=bool)
        target = self.arrays[names]
        self.rows_of[names][rows] = True
        for f, values in arrays.items():
            if f in self.labelled:
                self._emit_labelled(f, rows, first, strings, values)
            elif values.shape[1] == len(names):
                target[f][rows] = values
            elif values.shape[1] == 0:
                target[f][rows] = np.nan
            else:
                raise ValueError(
                    f'{self.topic} message {first}: {f} has {values.shape[1]} '
                    f'values for {len(names)} {self.names_field}s')

    def _emit_labelled(self, field: str, rows: Union[slice, np.ndarray], first: int,
                       strings: dict, values: np.ndarray) -> None:
        label_field, unit_field = self.labelled[field]
        labels = tuple(zip(strings[label_field], strings[unit_field]))
        if len(strings[label_field]) != len(strings[unit_field]) or \
                values.shape[1] != len(labels):
            raise ValueError(f'{self.topic} message {first}: {field} has {values.shape[1]} '
                             f'values, {label_field} {len(strings[label_field])} and '
                             f'{unit_field} {len(strings[unit_field])} entries')
        sets = self.label_sets[field]
        entry = sets.get(labels)
        if entry is None:
            entry = sets[labels] = [np.full((self.rank.size, len(labels)), np.nan),
                                    np.zeros(self.rank.size, dtype=bool), first]
        entry[0][rows] = values
        entry[1][rows] = True
        entry[2] = min(entry[2], first)

    def labelled_arrays(self) -> dict:
        """Return labelled field -> (labels, units, (n, n_labels) values).

        The labels are the union of every message's, in order of appearance; NaN
        where a message has not the label.
        """
        result = {}
        for field, sets in self.label_sets.items():
            order = sorted(sets, key=lambda labels: sets[labels][2])
            if len(order) == 1:
                labels, values = order[0], sets[order[0]][0]
            else:
                labels = tuple(dict.fromkeys(label for ls in order for label in ls))
                column = {label: j for j, label in enumerate(labels)}
                values = np.full((self.rank.size, len(labels)), np.nan)
                for ls in order:
                    data, rows, _ = sets[ls]
                    columns = np.array([column[label] for label in ls], dtype=np.int64)
                    values[np.ix_(rows, columns)] = data[rows]
            result[field] = (tuple(name for name, _ in labels),
                             tuple(unit for _, unit in labels), values)
        return result

    def merge_names(self) -> None:
        """Settle the columns: the union of every message's names, in order of appearance.

        Messages naming different sets (several muscle nodes each publishing
        their own muscles, or a JointState that changes its joints) leave NaN
        in the columns they do not name.
        """
        if not self.name_sets:
            return
        order = sorted(self.name_sets, key=self.name_sets.__getitem__)
        if len(order) == 1:
            self.names = order[0]
            self.arrays = self.arrays[order[0]]
            return
        union = tuple(dict.fromkeys(name for names in order for name in names))
        if any(len(set(names)) != len(names) for names in order):
            raise ValueError(f'{self.topic}: a message names a {self.names_field} twice')
        column = {name: j for j, name in enumerate(union)}
        merged = {f: np.full((self.rank.size, len(union)), np.nan) for f in self.float_fields}
        for names in order:
            rows = self.rows_of[names]
            columns = np.array([column[name] for name in names], dtype=np.int64)
            for f in self.float_fields:
                merged[f][np.ix_(rows, columns)] = self.arrays[names][f][rows]
        self.names = union
        self.arrays = merged

    def stamps(self, sec: str, nanosec: str) -> np.ndarray:
        """Time (ns) from a seconds and a nanoseconds field, (n,) int64."""
        return self.scalars[sec] * 1_000_000_000 + self.scalars[nanosec]

    def named_arrays(self) -> dict:
        """Return the (n, n_names) float64 outputs ((n, 0) if there was no message)."""
        if self.names is None:
            return {f: np.empty((self.rank.size, 0)) for f in self.float_fields}
        return self.arrays


def assemble(decoder: TopicDecoder, type_name: str) -> Decoded:
    """Build the result type of a topic of ``type_name`` from its finished ``decoder``."""
    topic = decoder.topic
    log, pub = decoder.log_time, decoder.publish_time
    if type_name == CLOCK:
        return Clock(topic, decoder.stamps('clock.sec', 'clock.nanosec'), log, pub)
    stamp = decoder.stamps('header.stamp.sec', 'header.stamp.nanosec')
    if type_name == WRENCH_STAMPED:
        values = decoder.scalars
        force, torque = (np.column_stack([values[f'wrench.{part}.{axis}'] for axis in 'xyz'])
                         for part in ('force', 'torque'))
        frames = [piece.strings.get('header.frame_id', '') for piece in decoder.pieces]
        return Wrenches(topic, frames[0] if frames else '', stamp, log, pub, force, torque)
    if type_name == CYCLING:
        decoder.merge_names()
        arrays = decoder.named_arrays()
        return Cycling(topic, decoder.names or (), decoder.frame_id, stamp, log, pub,
                       **{name: decoder.scalars[name] for name in CYCLING_SCALARS},
                       crank_torque=arrays[CYCLING_MUSCLE_SIGNAL])
    if type_name == JOINT_STATE:
        decoder.merge_names()
        return JointStates(topic, decoder.names or (), decoder.frame_id, stamp, log, pub,
                           **decoder.named_arrays())
    if type_name == MUSCLE_STATES:
        decoder.merge_names()
        arrays = decoder.named_arrays()
        recorded = 'fatigue' in arrays
        if not recorded:
            # A recording from before MuscleStates had fatigue: no model had fatigue then.
            arrays['fatigue'] = np.ones_like(arrays['force'])
        activation_recorded = 'activation' in arrays
        if not activation_recorded:
            # A recording from before MuscleStates had the voluntary activation.
            arrays['activation'] = np.where(np.isnan(arrays['force']), np.nan, 0.0)
        names, units, values = decoder.labelled_arrays().get(
            MODEL_STATE_VALUE, ((), (), np.empty((decoder.rank.size, 0))))
        return MuscleStates(topic, decoder.names or (), decoder.frame_id, stamp, log, pub,
                            **arrays, state_names=names, state_units=units,
                            state_values=values, fatigue_recorded=recorded,
                            activation_recorded=activation_recorded)
    n = decoder.rank.size
    channels: list = [()] * n
    settings = {s: [np.empty(0)] * n for s in STIMULATION_SIGNALS}
    for piece in decoder.pieces:
        names = tuple(piece.strings['channel'])
        rows = piece.rows
        rows = range(rows.start, rows.stop) if isinstance(rows, slice) else rows.tolist()
        for j, row in enumerate(rows):
            channels[row] = names
            for s in STIMULATION_SIGNALS:
                settings[s][row] = piece.arrays[s][j]
    return Stimulation(topic, stamp, log, pub, tuple(channels),
                       *(tuple(settings[s]) for s in STIMULATION_SIGNALS))
