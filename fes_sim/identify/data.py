"""The measurement to fit: a CSV file beside a scenario, or a recording and its own scenario.

CSV: a header row, a ``time`` column (s) and the measured column, named as
``--signal`` spells it (``force``, ``torque:right_knee``, ``angle:right_knee``)
or by its kind alone (``force``, ``torque``, ``angle``); other columns are
ignored. Rows need not fall on the exchange-step grid.

Recording: the scenario stored in it (as ``fes-sim run --from`` runs it
again; a voluntary drive from a topic takes the EMG this recording holds on
that topic, ``voluntary: {recording: RUN.mcap, topic: NAME}``), and the
recorded signal: the muscle's ``force`` of
``fes_sim_msgs/MuscleStates``, or the joint's ``effort`` (torque) or
``position`` (angle) of ``joint_states``, against the header stamps.
"""

import copy
import csv
from dataclasses import dataclass
from pathlib import Path
import tempfile

import numpy as np

from fes_sim.identify.simulate import Signal
from fes_sim.scenario import from_mapping, load, Scenario


@dataclass(frozen=True)
class Measurement:
    """Times (s) and values (the signal's unit) of one measured signal, with its scenario."""

    scenario: Scenario
    t: np.ndarray
    y: np.ndarray
    source: str


def read_csv(path: 'str | Path', signal: Signal) -> tuple[np.ndarray, np.ndarray]:
    """(time s, values) of the ``signal`` column of a CSV file; ValueError naming what lacks."""
    path = Path(path)
    try:
        with path.open(newline='', encoding='utf-8') as handle:
            rows = list(csv.reader(handle))
    except OSError as err:
        raise ValueError(f'--data {path}: cannot read: {err.strerror}') from None
    except UnicodeDecodeError:
        raise ValueError(f'--data {path}: not a text (CSV) file') from None
    if not rows:
        raise ValueError(f'--data {path}: empty file')
    header = [h.strip() for h in rows[0]]
    if 'time' not in header:
        raise ValueError(f'--data {path}: no column "time" (s); columns: {", ".join(header)}')
    for name in (signal.name, signal.kind):
        if name in header:
            column = header.index(name)
            break
    else:
        raise ValueError(f'--data {path}: no column {signal.name!r} for --signal '
                         f'{signal.name}; columns: {", ".join(header)}')
    t_col = header.index('time')
    t, y = [], []
    for line, row in enumerate(rows[1:], start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        try:
            t.append(float(row[t_col]))
            y.append(float(row[column]))
        except (ValueError, IndexError):
            raise ValueError(f'--data {path}: line {line}: time and {header[column]} must be '
                             f'numbers') from None
    return np.array(t), np.array(y)


def from_csv(scenario: 'Scenario | str | Path', data_path: 'str | Path', signal: Signal
             ) -> Measurement:
    """Return the scenario (or read its file) with the CSV measurement that goes with it."""
    if not isinstance(scenario, Scenario):
        scenario = load(scenario)
    t, y = read_csv(data_path, signal)
    return Measurement(scenario, t, y, str(data_path))


def recorded_scenario(rec: object) -> Scenario:
    """Return the scenario a recording ran (its attachment and geometry file).

    A voluntary drive from a topic gets the EMG the recording holds on it.
    """
    from fes_sim.recording.provenance import recorded_run
    recorded = recorded_run(rec)
    with tempfile.TemporaryDirectory(prefix='fes-sim-identify-') as workdir:
        scenario = load(recorded.write_files(Path(workdir)))
        if not scenario.emg_topics:
            return scenario
        data = copy.deepcopy(dict(scenario.data))
        for entry in data['muscles'].values():
            block = (entry or {}).get('voluntary')
            if isinstance(block, dict) and 'topic' in block and 'recording' not in block:
                block['recording'] = str(Path(rec.path).resolve())
        return from_mapping(data, Path(workdir))


def from_recording(path: 'str | Path', muscle: str, signal: Signal) -> Measurement:
    """Return the scenario a recording ran and its recorded ``signal`` (``muscle``'s force)."""
    from fes_sim.recording import Recording
    path = Path(path)
    if not path.exists():
        raise ValueError(f'{path}: no such recording')
    with Recording.open(path) as rec:
        scenario = recorded_scenario(rec)
        if signal.kind == 'force':
            states = rec.muscle_states()
            if muscle not in states.names:
                from fes_sim.identify.fit import check_muscle
                check_muscle(scenario, muscle)
                raise ValueError(f'{path}: no recorded muscle {muscle!r}; recorded: '
                                 f'{", ".join(states.names)}')
            t, y = states.t, states.force[:, states.index(muscle)]
        else:
            joints = rec.joint_states()
            column = joints.index(signal.joint)
            t = joints.t
            y = (joints.effort if signal.kind == 'torque' else joints.position)[:, column]
    return Measurement(scenario, np.asarray(t, dtype=float), np.asarray(y, dtype=float),
                       str(path))
