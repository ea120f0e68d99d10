"""Fatigue and the muscles' own states in recordings, and recordings made before them."""

import numpy as np
import pytest

from fes_sim.recording import McapWriter, Recording
from fes_sim.recording.decode import fields_of
from fes_sim.wire.fields import MUSCLE_SIGNALS
from fes_sim.wire.layout import decode_message, encode_message
from fes_sim.wire.messages import (MESSAGE_FIELDS, MUSCLE_STATES_V1_FIELDS,
                                   MUSCLE_STATES_V2_FIELDS)
from fes_sim.wire.primitives import FLOATS
import recording_samples as samples

MUSCLE_STATES = 'fes_sim_msgs/msg/MuscleStates'
# MuscleStates.msg as recordings made before fatigue and the model states hold it.
V1_SCHEMA = '\n'.join(['std_msgs/Header header', 'string[] name'] + [
    f'float64[] {s}' for s in ('u', 'alpha', 'k_c', 'f_c', 'eps_c', 'eps', 'length', 'force')]
) + '\n' + '=' * 80 + '\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n'


def test_fatigue_and_model_states_read_back_by_name_with_units(tmp_path):
    path = tmp_path / 'run.mcap'
    payloads = samples.write_sample(path, n_steps=40)[0]['/muscle_states']
    with Recording.open(path) as rec:
        muscles = rec.muscle_states()
        names, units, values = rec.model_states()
        c_n, unit = rec.model_state('right_hamstrings', 'c_n')
        with pytest.raises(KeyError, match=r"has no recorded state 'c_n'; its states: "
                                           r"\['k_c', 'f_c', 'eps_c', 'phi'\]"):
            rec.model_state('right_quadriceps', 'c_n')
    assert names == tuple(f'{m}/{s}' for m, s, _ in samples.MODEL_STATES)
    assert units == tuple(u for _, _, u in samples.MODEL_STATES)
    assert values.shape == (len(payloads), len(samples.MODEL_STATES))
    assert muscles.fatigue_recorded
    for i, data in enumerate(payloads):
        message = decode_message(data, MESSAGE_FIELDS[MUSCLE_STATES])
        assert np.array_equal(muscles.fatigue[i], message['fatigue'])
        assert np.array_equal(values[i], message['state_value'])
    assert unit == '1' and np.array_equal(c_n, values[:, names.index('right_hamstrings/c_n')])


def test_a_recording_from_before_fatigue_opens_with_fatigue_all_one(tmp_path):
    path = tmp_path / 'old.mcap'
    rng = np.random.default_rng(1)
    spec = MUSCLE_STATES_V1_FIELDS
    assert fields_of(MUSCLE_STATES, V1_SCHEMA) is spec
    writer = McapWriter(path)
    writer.add_topic('/muscle_states', MUSCLE_STATES, schema_text=V1_SCHEMA,
                     type_description_hash='RIHS01_' + '0' * 64)
    sent = []
    for k in range(20):     # enough for the bulk path and the one-by-one path
        values = {**samples.stamp(k * 1_000_000), 'name': samples.MUSCLES,
                  **{f: rng.random(4) for f, kind in spec if kind == FLOATS}}
        sent.append(values)
        writer.write('/muscle_states', encode_message(values, spec), k * 1_000_000)
    writer.close()
    with Recording.open(path) as rec:
        muscles = rec.muscle_states()
        assert rec.model_states()[0] == ()
        with pytest.raises(KeyError, match='none recorded'):
            rec.model_state('right_quadriceps', 'phi')
        columns = rec.columns('/muscle_states')
    assert not muscles.fatigue_recorded
    assert np.array_equal(muscles.fatigue, np.ones((20, 4)))
    assert np.array_equal(muscles.force, np.array([v['force'] for v in sent]))
    assert muscles.state_values.shape == (20, 0)
    assert not any('/' in name for name in columns)

    assert not muscles.activation_recorded
    assert np.array_equal(muscles.activation, np.zeros((20, 4)))


# MuscleStates.msg as recordings made before the voluntary activation hold it.
V2_SCHEMA = '\n'.join(['std_msgs/Header header', 'string[] name'] + [
    f'float64[] {s}' for s in MUSCLE_SIGNALS if s != 'activation'] + [
    'string[] state_name', 'string[] state_unit', 'float64[] state_value']
) + '\n' + '=' * 80 + '\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n'


def test_a_recording_from_before_the_activation_opens_with_it_all_zero(tmp_path):
    path = tmp_path / 'v2.mcap'
    rng = np.random.default_rng(2)
    spec = MUSCLE_STATES_V2_FIELDS
    assert fields_of(MUSCLE_STATES, V2_SCHEMA) is spec
    writer = McapWriter(path)
    writer.add_topic('/muscle_states', MUSCLE_STATES, schema_text=V2_SCHEMA,
                     type_description_hash='RIHS01_' + '0' * 64)
    sent = []
    for k in range(20):
        values = {**samples.stamp(k * 1_000_000), 'name': samples.MUSCLES,
                  'state_name': ('right_quadriceps/phi',), 'state_unit': ('1',),
                  **{f: rng.random(4) for f, kind in spec if kind == FLOATS}}
        values['state_value'] = rng.random(1)
        sent.append(values)
        writer.write('/muscle_states', encode_message(values, spec), k * 1_000_000)
    writer.close()
    with Recording.open(path) as rec:
        muscles = rec.muscle_states()
        phi, _ = rec.model_state('right_quadriceps', 'phi')
    assert muscles.fatigue_recorded and not muscles.activation_recorded
    assert np.array_equal(muscles.activation, np.zeros((20, 4)))
    assert np.array_equal(muscles.fatigue, np.array([v['fatigue'] for v in sent]))
    assert np.array_equal(phi, np.array([v['state_value'][0] for v in sent]))


def test_a_message_whose_state_arrays_disagree_is_refused(tmp_path):
    path = tmp_path / 'bad.mcap'
    writer = McapWriter(path)
    writer.add_topic('/muscle_states', MUSCLE_STATES)
    values = {**samples.stamp(0), 'name': ('m',), 'state_name': ('m/a', 'm/b'),
              'state_unit': ('1', '1'), 'state_value': [1.0],
              **{s: [0.0] for s in MUSCLE_SIGNALS}}
    writer.write('/muscle_states', encode_message(values, MESSAGE_FIELDS[MUSCLE_STATES]),
                 0)
    writer.close()
    with Recording.open(path) as rec, pytest.raises(ValueError, match='state_value has 1 values'):
        rec.muscle_states()
