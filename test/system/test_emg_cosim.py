"""Voluntary drives from EMG files in the co-simulation: the muscle nodes equal the engine."""

import numpy as np
import pytest

from fes_sim import scenario
from fes_sim.recording import Recording
from fes_sim.sim import engine
from fes_sim.wire.fields import MUSCLE_SIGNALS
from process_helpers import in_process, REPO

# Through the first EMG burst (0.5-0.7 s rise) and, in hybrid.yaml, the train from 0.2 s.
DURATION_S = 0.9


@pytest.mark.slow
@pytest.mark.parametrize('name, muscle_nodes', [('voluntary', 1), ('hybrid', 2)])
def test_a_cosimulation_with_voluntary_drives_equals_the_engine(tmp_path, capfd, name,
                                                                muscle_nodes):
    path = REPO / 'config' / f'{name}.yaml'
    out = tmp_path / 'run.mcap'
    code, err = in_process(capfd, 'run', path, '--duration', DURATION_S, '--output', out, '-q',
                           '--single-process', '--muscle-nodes', muscle_nodes)
    assert code == 0, err
    reference = engine.run(scenario.load(path), duration_s=DURATION_S)
    # The drive is on: the quadriceps pull by will by the end (no stimulation in voluntary).
    right = reference.muscle_names.index('right_quadriceps')
    assert reference.muscle['activation'][-1, right] > 0.05
    assert reference.muscle['force'][-1, right] > 10.0
    with Recording.open(out) as rec:
        assert rec.complete
        joints = rec.joint_states()
        muscles = rec.muscle_states()
    assert np.array_equal(joints.effort, reference.effort)
    # Each muscle node publishes its own muscles: gather them per step.
    rows = np.rint(muscles.t / scenario.load(path).step_s).astype(int)
    for signal in MUSCLE_SIGNALS:
        table = muscles.signal(signal)
        got = np.full_like(reference.muscle[signal], np.nan)
        for column, muscle in enumerate(muscles.names):
            present = ~np.isnan(table[:, column])
            got[rows[present], reference.muscle_names.index(muscle)] = table[present, column]
        assert np.array_equal(got, reference.muscle[signal]), signal
    # The activation is recorded and exported like every other muscle state.
    if muscle_nodes == 1:
        table = tmp_path / 'states.csv'
        code, err = in_process(capfd, 'export', out, '-o', table)
        assert code == 0, err
        exported = sorted(tmp_path.glob('states*muscle_states*.csv'))
        assert exported, sorted(p.name for p in tmp_path.iterdir())
        header = exported[0].read_text().splitlines()[0].split(',')
        assert 'activation.right_quadriceps' in header


@pytest.mark.slow
@pytest.mark.parametrize('muscle_nodes', [1, 2])
def test_the_m_wave_on_its_topics_equals_the_engines(tmp_path, capfd, muscle_nodes):
    """hybrid.yaml with an m_wave block: fes/mwave and fes/mwave/p2p are evoked_emg's."""
    from fes_sim.sim.mwave import evoked_emg
    import yaml
    data = scenario.read_yaml(REPO / 'config' / 'hybrid.yaml')
    data['m_wave'] = {'m_max_mv': 8.0}
    path = tmp_path / 'hybrid_mwave.yaml'
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    duration = 0.517        # not a whole number of 20-step blocks: the end's block too
    out = tmp_path / 'run.mcap'
    code, err = in_process(capfd, 'run', path, '--duration', duration, '--output', out, '-q',
                           '--single-process', '--muscle-nodes', muscle_nodes)
    assert code == 0, err
    sc = scenario.load(path)
    reference = evoked_emg(engine.run(sc, duration_s=duration), sc.m_wave)
    assert reference.waveform.any()                     # the 40 Hz train from 0.2 s
    with Recording.open(out) as rec:
        assert rec.complete
        wave, p2p = rec.emg('fes/mwave'), rec.emg('fes/mwave/p2p')
    for blocks, expected, rate in ((wave, reference.waveform, 2000.0),
                                   (p2p, reference.p2p_held, 1000.0)):
        got = np.full_like(expected, np.nan)
        for msg in blocks:
            n = msg['samples_per_muscle']
            assert msg['sampling_rate'] == rate
            assert msg['stamp_s'] == pytest.approx(msg['first_sample'] / rate, abs=1e-12)
            for j, muscle in enumerate(msg['name']):
                column = reference.muscle_names.index(muscle)
                got[msg['first_sample']:msg['first_sample'] + n, column] = \
                    msg['samples'][j * n:(j + 1) * n]
        assert np.array_equal(got, expected)
