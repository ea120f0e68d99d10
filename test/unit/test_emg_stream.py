"""Live EMG blocks (fes_sim_msgs/Emg) in the muscle core: the file's numbers, bad ones refused."""

import numpy as np
import pytest

from fes_sim import scenario
from fes_sim.files import config_dir
from fes_sim.muscle.emg.stream import EmgRejection, EmgStreams
from fes_sim.muscle.emg.voluntary import read_emg_csv
from fes_sim.sim import engine
from fes_sim.sim.lockstep.cores import MuscleCore
from fes_sim.sim.voluntary import VoluntaryDrives

RATE_HZ = 2000.0
BLOCK = 40            # samples per muscle and message: 50 messages per second at 2 kHz
MUSCLES = ('right_quadriceps', 'right_hamstrings', 'left_quadriceps')
TOPIC_SCENARIO = config_dir() / 'voluntary_topic.yaml'


def emg_blocks(block: int = BLOCK):
    """(stamp s, first sample, samples muscle after muscle) of config/voluntary_emg.csv."""
    time, columns = read_emg_csv(config_dir() / 'voluntary_emg.csv')
    for first in range(0, time.size, block):
        last = min(first + block, time.size)
        yield float(time[first]), first, last - first, np.concatenate(
            [columns[m][first:last] for m in MUSCLES])


def run_core(sc, steps: int, feed=None):
    """Muscle states of a MuscleCore with every joint held, (steps, signals, muscles)."""
    core = MuscleCore(sc)
    body = core.coupling.body
    joints = np.stack([body.joint_positions(body.initial_state()[0]),
                       body.joint_velocities(body.initial_state()[1])])
    out = []
    for k in range(steps):
        if feed is not None:
            feed(core, k)
        core.put_joint_state(k, joints)
        assert core.ready()
        core.advance()
        out.append(core.signals.copy())
    return core, np.array(out)


def test_the_topic_scenario_is_the_file_scenario_with_a_topic():
    topic, file = scenario.load(TOPIC_SCENARIO), scenario.load(config_dir() / 'voluntary.yaml')
    assert topic.emg_topics == ('emg',) and file.emg_topics == ()
    assert topic.muscle_names == file.muscle_names
    for a, b in zip(topic.voluntary, file.voluntary):
        assert a.topic == 'emg' and a.mvc == b.mvc and a.activation == b.activation


def test_blocks_over_a_topic_give_the_muscle_states_of_the_file_bit_for_bit():
    """Each block sent once the muscles reach its first sample: nothing late."""
    steps = 900            # through the first burst's rise (0.5-0.7 s)
    _, by_file = run_core(scenario.load(config_dir() / 'voluntary.yaml'), steps)
    blocks = list(emg_blocks())
    sent = []

    def feed(core, k):
        t = k * core.time.dt
        while len(sent) < len(blocks) and blocks[len(sent)][0] <= t + 1e-9:
            stamp, first, n, samples = blocks[len(sent)]
            verdict = core.put_emg('emg', stamp, MUSCLES, RATE_HZ, first, n, samples, 'amp')
            assert verdict.accepted and not verdict.notes, verdict
            sent.append(first)
    core, by_topic = run_core(scenario.load(TOPIC_SCENARIO), steps, feed)
    assert np.array_equal(by_topic, by_file)
    assert core.emg.counts.late == 0 and core.emg.counts.total_rejected == 0
    assert core.emg.counts.accepted == len(sent)
    # The drive is on: the right quadriceps' activation (the signals' last row) is up.
    assert by_topic[-1, -1, 0] > 0.05


def test_the_engine_refuses_a_topic_drive_naming_the_key():
    with pytest.raises(ValueError, match=r'right_quadriceps\.voluntary\.topic: EMG from a topic '
                                         r"\('emg'\) reaches only the muscle nodes"):
        engine.run(scenario.load(TOPIC_SCENARIO), duration_s=0.01)
    with pytest.raises(ValueError, match='the engine has no topic'):
        VoluntaryDrives(scenario.load(TOPIC_SCENARIO))


def streams(timeout_s: float = 0.2) -> EmgStreams:
    sc = scenario.load(TOPIC_SCENARIO)
    return EmgStreams({d.muscle: d for d in sc.voluntary}, timeout_s)


def good(first: int = 0, n: int = 4, muscles=MUSCLES, value: float = 0.1):
    return {'stamp_s': first / RATE_HZ, 'names': list(muscles), 'rate_hz': RATE_HZ,
            'first_sample': first, 'samples_per_muscle': n,
            'samples': np.full(n * len(muscles), value)}


@pytest.mark.parametrize('change, rejection, words', [
    ({'samples': np.array([0.1, np.nan] + [0.1] * 10)}, EmgRejection.NON_FINITE,
     "sample 1 of 'right_quadriceps' is nan"),
    ({'samples': np.zeros(5)}, EmgRejection.LENGTH_MISMATCH, '5 samples for 3 muscles'),
    ({'rate_hz': 500.0}, EmgRejection.SAMPLING_RATE, 'raw EMG needs >= 1000 Hz'),
    ({'rate_hz': float('inf')}, EmgRejection.SAMPLING_RATE, 'must be a positive number'),
    ({'names': ['right_quadriceps', 'right_vasti', 'left_quadriceps']},
     EmgRejection.UNKNOWN_MUSCLE, "'right_vasti' is not a muscle the scenario drives by emg"),
    ({'names': ['right_quadriceps', 'right_quadriceps', 'left_quadriceps']},
     EmgRejection.DUPLICATE_MUSCLE, "'right_quadriceps' is named twice"),
])
def test_bad_emg_is_rejected_whole_with_its_reason(change, rejection, words):
    live = streams()
    verdict = live.put('emg', **{**good(), **change})
    assert verdict.rejection is rejection and words in verdict.reason
    assert live.counts.rejected[rejection.value] == 1 and live.counts.accepted == 0
    assert words in live.counts.last_problem
    # Nothing of it was taken: a good block afterwards starts the stream from rest.
    assert live.put('emg', **good()).accepted
    assert live.channels['right_quadriceps'].next_sample == 4


def test_a_block_out_of_order_or_at_another_rate_is_rejected_a_gap_counted():
    live = streams()
    assert live.put('emg', **good(0)).accepted
    assert live.put('emg', **good(4)).accepted
    repeat = live.put('emg', **good(4))
    assert repeat.rejection is EmgRejection.OUT_OF_ORDER
    assert 'first_sample 4' in repeat.reason and 'before sample 8' in repeat.reason
    assert live.put('emg', **good(0)).rejection is EmgRejection.OUT_OF_ORDER
    other = live.put('emg', **{**good(8), 'rate_hz': 4000.0})
    assert other.rejection is EmgRejection.SAMPLING_RATE and 'runs at 2000 Hz' in other.reason
    gap = live.put('emg', **good(20))
    assert gap.accepted and 'samples 8-19' in gap.notes[0] and live.counts.gaps == 3
    assert live.counts.accepted == 3 and live.counts.total_rejected == 3
    assert dict(live.counts.key_values())['rejected_out_of_order'] == '2'


def test_a_silent_amplifier_goes_stale_after_the_timeout_and_late_blocks_are_counted():
    live = streams(timeout_s=0.2)
    rng = np.random.default_rng(4)
    for first in range(0, 200, 40):   # 0.1 s of raw noise
        block = good(first, 40)
        block['samples'] = 0.2 * rng.standard_normal(block['samples'].size)
        assert live.put('emg', **block).accepted
    last = 199 / RATE_HZ
    assert live.excitation_at('right_quadriceps', -0.001) == 0.0     # before the first
    held = live.excitation_at('right_quadriceps', last)
    assert held > 0.0
    assert live.excitation_at('right_quadriceps', last + 0.2) == held
    assert live.excitation_at('right_quadriceps', last + 0.2011) == 0.0
    # A block whose samples start before the muscles' next step: taken, counted late.
    verdict = live.put('emg', **good(200, 40), now_s=0.2)
    assert verdict.accepted and 'late' in verdict.notes[-1] and live.counts.late == 1
    assert streams(timeout_s=0.0).excitation_at('left_quadriceps', 5.0) == 0.0


def test_an_amplifier_on_the_wall_clock_is_anchored_at_its_arrival():
    """Stamps 1.7e9 s: the first block starts when it came, the others follow by index."""
    wall, live = 1.7e9, streams(timeout_s=0.0)
    rng = np.random.default_rng(5)
    for j, first in enumerate(range(0, 400, 40)):
        block = good(first, 40)
        block['stamp_s'] = wall + first / RATE_HZ + 0.003 * (j % 2)     # jittery clock
        block['samples'] = 0.2 * rng.standard_normal(block['samples'].size)
        verdict = live.put('emg', **block, now_s=0.5 + 0.02 * j)
        assert verdict.accepted
        assert ('anchored at its arrival' in ' '.join(verdict.notes)) == (j == 0)
    assert live.counts.late == 0
    channel = live.channels['right_quadriceps']
    times = np.concatenate([b[0] for b in channel.blocks])
    np.testing.assert_allclose(times, 0.5 + np.arange(400) / RATE_HZ, rtol=0, atol=1e-12)
    assert live.excitation_at('right_quadriceps', 0.499) == 0.0
    assert live.excitation_at('right_quadriceps', 0.6) > 0.0
    # Stamped with the run's time (within ANCHOR_S): the stamps are used.
    near = streams()
    near.put('emg', **{**good(0, 40), 'stamp_s': 3.0}, now_s=0.5)
    assert near.channels['right_quadriceps'].blocks[0][0][0] == 3.0
