"""A muscle's ``voluntary`` block in a scenario: every key checked, the EMG file read."""

import numpy as np
import pytest

from fes_sim.files import config_dir
from fes_sim.scenario import from_mapping, load


def scenario(tmp_path, voluntary, csv='time,right_quadriceps\n0.0,0.1\n0.5,0.4\n'):
    (tmp_path / 'emg.csv').write_text(csv)
    return from_mapping({
        'name': 'v', 'duration': 0.1,
        'body': {'posture': 'standing', 'free_joints': []},
        'muscles': {'right_quadriceps': {'type': 'quadriceps', 'voluntary': voluntary},
                    'right_hamstrings': {'type': 'hamstrings'}}}, tmp_path)


def test_an_envelope_file_beside_the_scenario_is_read(tmp_path):
    sc = scenario(tmp_path, {'file': 'emg.csv', 'signal': 'envelope', 'emd_s': 0.02})
    drive, none = sc.voluntary
    assert none is None and sc.has_voluntary
    assert drive.activation.emd_s == 0.02 and drive.activation.gamma1 == -0.96
    np.testing.assert_array_equal(drive.excitation_at([-0.1, 0.0, 0.3, 0.5, 0.6]),
                                  [0.0, 0.1, 0.1, 0.4, 0.0])


def test_a_scenario_without_voluntary_blocks_has_none(tmp_path):
    assert not load(config_dir() / 'isometric.yaml').has_voluntary
    assert load(config_dir() / 'isometric.yaml').voluntary == ()


def test_the_shipped_raw_emg_file_is_found_in_config(tmp_path):
    sc = load(config_dir() / 'voluntary.yaml')
    drive = sc.voluntary[0]
    assert drive.signal == 'raw' and drive.rate_hz == pytest.approx(2000.0)
    assert drive.mvc == 0.2647 and drive.file.name == 'voluntary_emg.csv'


def test_raw_without_mvc_uses_the_file_maximum(tmp_path):
    t = np.arange(4000) / 2000.0
    raw = np.sin(2 * np.pi * 80 * t) * (t > 0.5)
    csv = 'time,right_quadriceps\n' + ''.join(f'{a:.6f},{b:.6f}\n' for a, b in zip(t, raw))
    drive = scenario(tmp_path, {'file': 'emg.csv', 'signal': 'raw'}, csv).voluntary[0]
    assert drive.mvc > 0.0 and drive.excitation.max() == 1.0


def test_a_topic_is_accepted_and_checked(tmp_path):
    drive = scenario(tmp_path, {'topic': 'fes/emg', 'signal': 'raw', 'mvc': 0.3}).voluntary[0]
    assert drive.topic == 'fes/emg' and drive.file is None
    with pytest.raises(ValueError, match=r'voluntary\.mvc: raw EMG from a topic needs mvc'):
        scenario(tmp_path, {'topic': 'fes/emg', 'signal': 'raw'})


HEAD = 'scenario.muscles.right_quadriceps.voluntary'


@pytest.mark.parametrize('voluntary, csv, match', [
    ({'file': 'emg.csv', 'signal': 'envelope', 'gain': 2}, None, "unknown key 'gain'"),
    ({'file': 'emg.csv'}, None, r'\.signal: must be one of envelope, raw'),
    ({'file': 'emg.csv', 'signal': 'envelope', 'mvc': 0.3}, None, r'\.mvc: only raw EMG'),
    ({'file': 'emg.csv', 'signal': 'raw', 'mvc': -1}, None, r'\.mvc: must be a positive'),
    ({'file': 'emg.csv', 'topic': 'fes/emg', 'signal': 'raw'}, None, 'exactly one of file'),
    ({'signal': 'raw'}, None, 'exactly one of file'),
    ({'file': 'missing.csv', 'signal': 'raw'}, None, r"\.file: 'missing\.csv' not found"),
    ({'file': 'emg.csv', 'signal': 'envelope', 'gamma1': 1.5}, None, r'\.gamma1: must satisfy'),
    ({'file': 'emg.csv', 'signal': 'envelope', 'shape_a': -4}, None, r'\.shape_a: must be in'),
    ({'file': 'emg.csv', 'signal': 'envelope', 'emd_s': 'long'}, None, r'\.emd_s: must be a'),
    ({'topic': '/abs', 'signal': 'envelope'}, None, r'\.topic: must be a relative'),
    ({'file': 'emg.csv', 'signal': 'envelope'}, 'time,left_quadriceps\n0.0,0.1\n',
     "has no column 'right_quadriceps'"),
    ({'file': 'emg.csv', 'signal': 'envelope'}, 'time,right_quadriceps\n0.0,nan\n',
     'must be finite'),
    ({'file': 'emg.csv', 'signal': 'envelope'}, 'time,right_quadriceps\n0.0,1.5\n',
     r'an envelope lies in \[0, 1\]'),
    ({'file': 'emg.csv', 'signal': 'envelope'}, 'time,right_quadriceps\n0.1,0.1\n0.1,0.2\n',
     'time must increase strictly'),
    ({'file': 'emg.csv', 'signal': 'raw'},
     'time,right_quadriceps\n' + ''.join(f'{k * 0.002:.3f},0.1\n' for k in range(50)),
     'below 1000 Hz'),
    ({'file': 'emg.csv', 'signal': 'raw'}, 'time,right_quadriceps\n0.0,0.1\n0.001,x\n',
     'not a number'),
    ({'file': 'emg.csv', 'signal': 'raw'}, 'when,right_quadriceps\n0.0,0.1\n',
     'must start with a "time" column'),
    ('emg.csv', None, 'must be a mapping'),
])
def test_bad_voluntary_blocks_and_bad_emg_are_refused_by_name(tmp_path, voluntary, csv, match):
    kwargs = {} if csv is None else {'csv': csv}
    with pytest.raises(ValueError, match=match) as err:
        scenario(tmp_path, voluntary, **kwargs)
    assert str(err.value).startswith(HEAD)


def test_a_misspelt_voluntary_key_at_the_muscle_level_is_suggested(tmp_path):
    with pytest.raises(ValueError, match="unknown key 'voluntry'.*did you mean 'voluntary'"):
        from_mapping({'name': 'v', 'duration': 0.1,
                      'muscles': {'right_quadriceps': {'type': 'quadriceps',
                                                       'voluntry': {}}}}, tmp_path)
