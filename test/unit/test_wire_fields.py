"""The message field tuples (fes_sim.wire.fields) agree with the .msg files and the kernel."""

from pathlib import Path

import numpy as np
import pytest

from fes_sim.muscle import kernel
from fes_sim.wire import fields, messages
from fes_sim.wire.primitives import FLOATS

MSG_DIR = Path(__file__).resolve().parents[2] / 'msg_defs' / 'msg'


def msg_fields(msg_file: Path) -> tuple:
    """(type, name) of every field of a .msg file, in order."""
    found = []
    for line in msg_file.read_text(encoding='utf-8').splitlines():
        words = line.split('#', 1)[0].split()
        if len(words) == 2:
            found.append((words[0], words[1]))
    return tuple(found)


def float_arrays(msg_file: Path) -> tuple:
    """Names of the float64[] fields of a .msg file, in order."""
    return tuple(name for kind, name in msg_fields(msg_file) if kind == 'float64[]')


def test_muscle_signals_are_the_float_arrays_of_muscle_states_msg():
    """The per-muscle arrays, then the model states: name, unit, value."""
    assert float_arrays(MSG_DIR / 'MuscleStates.msg') == \
        fields.MUSCLE_SIGNALS + (fields.MODEL_STATE_VALUE,)
    assert msg_fields(MSG_DIR / 'MuscleStates.msg')[-3:] == (
        ('string[]', fields.MODEL_STATE_NAME), ('string[]', fields.MODEL_STATE_UNIT),
        ('float64[]', fields.MODEL_STATE_VALUE))


def test_the_muscle_states_spec_is_the_msg_file_in_order():
    """Every field of MuscleStates.msg after the header, with its kind, in order."""
    spec = messages.MESSAGE_FIELDS['fes_sim_msgs/msg/MuscleStates']
    assert tuple((kind, name) for name, kind in spec if not name.startswith('header.')) == \
        msg_fields(MSG_DIR / 'MuscleStates.msg')[1:]
    # The spec of recordings made before fatigue and the model states.
    assert messages.MUSCLE_STATES_V1_FIELDS == spec[:len(messages.HEADER_FIELDS) + 1 + 8]
    assert 'fatigue' not in dict(messages.MUSCLE_STATES_V1_FIELDS)
    # The spec of recordings made before the voluntary activation: all but it.
    assert messages.MUSCLE_STATES_V2_FIELDS == tuple(f for f in spec if f[0] != 'activation')
    assert len(messages.MUSCLE_STATES_V2_FIELDS) == len(spec) - 1


def test_the_emg_spec_is_the_msg_file_in_order():
    spec = messages.EMG_FIELDS
    assert tuple((kind, name) for name, kind in spec if not name.startswith('header.')) == \
        msg_fields(MSG_DIR / 'Emg.msg')[1:]
    assert msg_fields(MSG_DIR / 'Emg.msg')[0] == ('std_msgs/Header', 'header')


def test_stimulation_signals_are_the_float_arrays_of_stimulation_msg():
    assert fields.STIMULATION_SIGNALS == float_arrays(MSG_DIR / 'Stimulation.msg')


def test_the_kernel_and_the_codec_use_the_one_tuple():
    assert kernel.SIGNALS is fields.MUSCLE_SIGNALS
    for type_name, signals in (('sensor_msgs/msg/JointState', fields.JOINT_SIGNALS),
                               ('fes_sim_msgs/msg/MuscleStates', fields.MUSCLE_SIGNALS),
                               ('fes_sim_msgs/msg/Stimulation', fields.STIMULATION_SIGNALS)):
        spec = messages.MESSAGE_FIELDS[type_name]
        per_name = tuple(f for f, kind in spec if kind == FLOATS and
                         f != fields.MODEL_STATE_VALUE)
        assert per_name == signals


def test_the_kernel_writes_each_signal_into_the_row_of_its_name():
    """signals_into's row i is the quantity MUSCLE_SIGNALS[i] names."""
    n = 2
    state = np.arange(n * kernel.N_STATE, dtype=float).reshape(n, kernel.N_STATE)
    out = 1000.0 + np.arange(n * kernel.N_OUT, dtype=float).reshape(n, kernel.N_OUT)
    dst = np.full((len(kernel.SIGNALS), n), np.nan)
    kernel.signals_into(state, out, dst)
    expected = {'u': out[:, kernel.OUT_U], 'alpha': state[:, kernel.ALPHA],
                'k_c': state[:, kernel.K_C], 'f_c': state[:, kernel.F_C],
                'eps_c': state[:, kernel.EPS_C], 'eps': out[:, kernel.OUT_EPS],
                'length': out[:, kernel.OUT_LENGTH], 'force': out[:, kernel.OUT_FORCE],
                'fatigue': out[:, kernel.OUT_FATIGUE], 'activation': state[:, kernel.VOL]}
    for row, name in enumerate(fields.MUSCLE_SIGNALS):
        np.testing.assert_array_equal(dst[row], expected[name], err_msg=name)


def test_model_state_labels_split_back():
    label = fields.model_state_label('right_quadriceps', 'c_n')
    assert label == 'right_quadriceps/c_n'
    assert fields.split_model_state_label(label) == ('right_quadriceps', 'c_n')
    for bad in ('c_n', '/c_n', 'right_quadriceps/'):
        with pytest.raises(ValueError, match='muscle/state'):
            fields.split_model_state_label(bad)


def test_the_cycling_spec_is_the_msg_file_in_order():
    """Every field of Cycling.msg after the header, with its kind, in order."""
    spec = messages.MESSAGE_FIELDS['fes_sim_msgs/msg/Cycling']
    kinds = {'float64': 'float64', 'string[]': 'string[]', 'float64[]': 'float64[]'}
    got = tuple((kind, name) for name, kind in spec if not name.startswith('header.'))
    want = msg_fields(MSG_DIR / 'Cycling.msg')[1:]
    assert tuple(name for _, name in got) == tuple(name for _, name in want)
    assert tuple(kinds[k] for k, _ in want) == ('float64',) * len(fields.CYCLING_SCALARS) + (
        'string[]', 'float64[]')
    assert tuple(name for _, name in want[:len(fields.CYCLING_SCALARS)]) == \
        fields.CYCLING_SCALARS
    assert want[-1] == ('float64[]', fields.CYCLING_MUSCLE_SIGNAL)


def test_a_cycling_message_decodes_to_what_was_packed():
    from fes_sim.wire.layout import decode_message
    layout = messages.cycling_layout('body', ('right_vasti', 'left_vasti'))
    layout.view(fields.CYCLING_MUSCLE_SIGNAL)[:] = (1.5, -0.25)
    data = layout.pack((3, 4000, 6.28, 50.0, 3.0, -5.25, 15.5, 2.0))
    values = decode_message(data, messages.MESSAGE_FIELDS['fes_sim_msgs/msg/Cycling'])
    assert values['header.frame_id'] == 'body' and values['header.stamp.nanosec'] == 4000
    assert [values[f] for f in fields.CYCLING_SCALARS] == [6.28, 50.0, 3.0, -5.25, 15.5, 2.0]
    assert list(values['name']) == ['right_vasti', 'left_vasti']
    assert list(values[fields.CYCLING_MUSCLE_SIGNAL]) == [1.5, -0.25]
