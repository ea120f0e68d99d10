"""Bad stimulation input (docs/bad_input.md): the guard and MuscleCore.put_stimulation.

Each test checks one row of the catalogue's stimulation table. The
messages go through :meth:`fes_sim.sim.lockstep.cores.MuscleCore.put_stimulation`, the
very call the muscle node makes for every ``fes/stimulation`` message, and
the muscles are stepped afterwards to check that no state turns NaN.
"""

import math

import numpy as np
import pytest

from fes_sim import scenario
from fes_sim.body.urdf import JOINT_NAMES
from fes_sim.files import config_dir
from fes_sim.sim.lockstep.cores import MuscleCore
from fes_sim.stimulation.guard import Rejection

SWING_UP = scenario.load(config_dir() / 'swing_up.yaml')
Q = 'right_quadriceps'
H = 'right_hamstrings'
ZERO = np.zeros((2, len(JOINT_NAMES)))   # joint state: positions, velocities
GOOD = (300e-6, 0.05, 40.0)          # s, A, Hz: inside every channel's range


def lockstep_core() -> MuscleCore:
    """Muscles that wait every step for the internal stimulator (as in swing_up)."""
    return MuscleCore(SWING_UP, lockstep_sources=['stimulator'], max_ahead_steps=64)


def free_core(timeout_s: float = 0.0) -> MuscleCore:
    """Muscles that only take free-running commands (as in external_control)."""
    return MuscleCore(SWING_UP, lockstep_sources=[], free_running_timeout_s=timeout_s)


def step(core: MuscleCore, n: int = 1) -> None:
    """Advance n steps, giving the joint state (and lockstep 'no change') each one needs."""
    for _ in range(n):
        core.put_joint_state(core.k, ZERO)
        for source in core.sources:
            if core._horizon[source] < core.k:
                core.put_stimulation(source, core.k, [], [], [], [])
        assert core.ready()
        core.advance()


def assert_finite(core: MuscleCore) -> None:
    # The float64[] fields of fes_sim_msgs/MuscleStates: what the node publishes.
    for name in ('u', 'alpha', 'k_c', 'f_c', 'eps_c', 'eps', 'length', 'force'):
        values = getattr(core.muscles, name)
        assert np.all(np.isfinite(values)), f'{name} = {values}'
    for name in ('pulse_width', 'intensity', 'frequency'):
        assert np.all(np.isfinite(getattr(core.muscles, name)))


def setting(core: MuscleCore, channel: str) -> tuple:
    i = core.muscles.index(channel)
    m = core.muscles
    return (m.pulse_width[i], m.intensity[i], m.frequency[i])


def send_free(core: MuscleCore, channels, pw, i, f, k=0):
    return core.put_stimulation('controller', k, channels, pw, i, f)


@pytest.mark.parametrize('field, value', [
    ('pulse_width', math.nan),
    ('intensity', math.inf),
    ('frequency', -math.inf),
], ids=['pulse_width-nan', 'intensity-inf', 'frequency-minus-inf'])
def test_non_finite_value_is_rejected(field, value):
    core = free_core()
    values = dict(zip(('pulse_width', 'intensity', 'frequency'), GOOD))
    values[field] = value
    verdict = send_free(core, [Q], [values['pulse_width']], [values['intensity']],
                        [values['frequency']])
    assert verdict.rejection == Rejection.NON_FINITE
    assert f'{field} of {Q!r} is {value!r} ' in verdict.reason
    step(core, 20)
    assert setting(core, Q) == (0.0, 0.0, 0.0)       # nothing applied
    assert core.counts.rejected['non_finite'] == 1
    assert core.counts.last_problem.startswith("from 'controller': rejected: ")
    assert_finite(core)


def test_negative_value_is_clamped_to_zero():
    core = free_core()
    verdict = send_free(core, [Q], [-1e-4], [0.05], [40.0])
    assert verdict.accepted
    assert verdict.clamped == (f'pulse_width of {Q} = -0.0001 s clamped to 0 (range [0, 0.0005])',)
    step(core, 20)
    assert setting(core, Q) == (0.0, 0.05, 40.0)
    assert core.counts.clamped_values == 1
    assert_finite(core)


@pytest.mark.parametrize('index, value, top', [
    (0, 600e-6, 500e-6),     # pulse width beyond pw_max_s
    (1, 0.5, 0.1),           # intensity beyond i_max_a
    (2, 1000.0, 100.0),      # frequency beyond f_max_hz
], ids=['pulse_width', 'intensity', 'frequency'])
def test_value_beyond_its_limit_is_clamped_to_the_limit(index, value, top):
    core = free_core()
    values = list(GOOD)
    values[index] = value
    verdict = send_free(core, [Q], [values[0]], [values[1]], [values[2]])
    assert verdict.accepted and len(verdict.clamped) == 1
    assert f'clamped to {top:g}' in verdict.clamped[0]
    step(core, 50)
    expected = list(GOOD)
    expected[index] = top
    assert setting(core, Q) == tuple(expected)
    assert_finite(core)
    assert np.all(core.muscles.f_c >= 0.0)


def test_arrays_of_different_lengths_are_rejected():
    core = free_core()
    verdict = send_free(core, [Q, H], [300e-6], [0.05, 0.05], [40.0, 40.0])
    assert verdict.rejection == Rejection.LENGTH_MISMATCH
    assert verdict.reason == ('arrays of different lengths: 2 channels, 1 pulse widths, '
                              '2 intensities, 2 frequencies')
    step(core, 5)
    assert setting(core, Q) == setting(core, H) == (0.0, 0.0, 0.0)
    assert_finite(core)


def test_unknown_channel_rejects_the_whole_message():
    core = free_core()
    verdict = send_free(core, [Q, 'right_quads'], [300e-6] * 2, [0.05] * 2, [40.0] * 2)
    assert verdict.rejection == Rejection.UNKNOWN_CHANNEL
    assert "'right_quads' is not a muscle of the scenario" in verdict.reason
    assert Q in verdict.reason           # the known names are listed
    step(core, 5)
    assert setting(core, Q) == (0.0, 0.0, 0.0)   # all or nothing
    assert_finite(core)


def test_channel_named_twice_is_rejected():
    core = free_core()
    verdict = send_free(core, [Q, Q], [300e-6, 100e-6], [0.05] * 2, [40.0] * 2)
    assert verdict.rejection == Rejection.DUPLICATE_CHANNEL
    assert verdict.reason == f"channel named twice: ['{Q}']"
    step(core, 5)
    assert setting(core, Q) == (0.0, 0.0, 0.0)
    assert ('rejected_duplicate_channel', '1') in core.counts.key_values()


def test_empty_message_changes_nothing_and_is_no_keep_alive():
    core = free_core(timeout_s=0.01)            # 10 steps
    assert send_free(core, [Q], *([v] for v in GOOD)).accepted
    step(core, 5)
    empty = send_free(core, [], [], [], [], k=5)
    assert empty.accepted and empty.channels == ()
    step(core, 3)
    assert setting(core, Q) == GOOD              # held, not changed by the empty message
    switched = []
    for _ in range(10):
        step(core)
        switched += core.switched_off
    assert switched == [Q]                       # the empty message did not refresh it
    assert setting(core, Q) == (0.0, 0.0, 0.0)
    assert core.counts.accepted == 2 and core.counts.total_rejected == 0


def test_lockstep_stamp_off_the_step_grid_is_rejected():
    core = lockstep_core()
    verdict = core.put_stimulation('stimulator', None, [Q], *([v] for v in GOOD))
    assert verdict.rejection == Rejection.STAMP_OFF_GRID
    assert "lockstep source 'stimulator'" in verdict.reason
    core.put_joint_state(0, ZERO)
    assert not core.ready()                      # it is no input of step 0
    step(core, 3)
    assert setting(core, Q) == (0.0, 0.0, 0.0)


def test_lockstep_stamp_older_than_the_current_step_is_rejected():
    core = lockstep_core()
    step(core, 10)
    verdict = core.put_stimulation('stimulator', 4, [Q], *([v] for v in GOOD))
    assert verdict.rejection == Rejection.STAMP_LATE
    assert 'stamp t = 0.004 s' in verdict.reason and 'step t = 0.01 s' in verdict.reason
    step(core, 5)
    assert setting(core, Q) == (0.0, 0.0, 0.0)
    assert core.counts.rejected['stamp_late'] == 1


def test_lockstep_stamp_far_ahead_is_rejected_and_the_muscles_still_wait():
    core = lockstep_core()
    step(core, 2)
    verdict = core.put_stimulation('stimulator', 1_000_000, [Q], *([v] for v in GOOD))
    assert verdict.rejection == Rejection.STAMP_AHEAD
    assert 'more than 64 steps ahead' in verdict.reason
    core.put_joint_state(core.k, ZERO)
    assert not core.ready()                      # still waits for the stimulator's step 2
    # A stamp within the window is the ordinary run-ahead of the stimulator.
    assert core.put_stimulation('stimulator', core.k + 64, [Q], *([v] for v in GOOD)).accepted
    while core.k <= 66:
        core.put_joint_state(core.k, ZERO)
        assert core.ready()
        core.advance()
    assert setting(core, Q) == GOOD
    assert_finite(core)


@pytest.mark.parametrize('k', [None, 10**9, 0], ids=['off-grid', 'far-future', 'old'])
def test_free_running_stamp_is_not_used(k):
    core = free_core()
    step(core, 20)
    verdict = send_free(core, [Q], *([v] for v in GOOD), k=k)
    assert verdict.accepted
    assert setting(core, Q) == (0.0, 0.0, 0.0)   # not before the next step boundary
    step(core)
    assert setting(core, Q) == GOOD
    assert core.counts.total_rejected == 0


def test_rejected_lockstep_content_still_counts_as_that_steps_input():
    core = lockstep_core()
    verdict = core.put_stimulation('stimulator', 0, [Q], [math.nan], [0.05], [40.0])
    assert verdict.rejection == Rejection.NON_FINITE
    core.put_joint_state(0, ZERO)
    assert core.ready()                          # the run does not stall on it
    core.advance()
    assert core.k == 1 and setting(core, Q) == (0.0, 0.0, 0.0)
    assert_finite(core)


def test_initial_output_repeated_until_the_run_starts_is_counted_once():
    # Not a catalogue row: the diagnostics counts must not depend on how often
    # the stimulator re-sent its t_0 output before the first permit (test_determinism).
    core = lockstep_core()
    for _ in range(5):
        core.put_stimulation('stimulator', 0, [Q], *([v] for v in GOOD))
    assert core.counts.accepted == 1
    step(core)
    assert setting(core, Q) == GOOD
    core.put_stimulation('stimulator', 0, [Q], *([v] for v in GOOD))   # a late repeat
    assert core.counts.accepted == 1


def test_limits_come_from_each_muscles_family():
    # A Ding 2003 muscle with its own pulse-width limit beside a DEMAR one:
    # the guard clamps each to its own channel's limit.
    from fes_sim.stimulation.guard import check, limits_of
    data = scenario.read_yaml(config_dir() / 'swing_up.yaml')
    data['muscles'][Q] = {'type': 'quadriceps', 'model': 'ding2003',
                          'params': {'pw_max_s': 450e-6, 'f_max_hz': 60.0}}
    data['stimulation'][0]['frequency'] = 50.0
    s = scenario.from_mapping(data)
    limits = limits_of(s.muscle_names, s.muscle_params)
    assert (limits[Q].pw_max_s, limits[Q].f_max_hz) == (450e-6, 60.0)
    assert limits[H].pw_max_s == 500e-6
    verdict = check([Q, H], [480e-6, 480e-6], [0.05, 0.05], [80.0, 80.0], limits)
    assert verdict.accepted
    assert list(verdict.pulse_width) == [450e-6, 480e-6]
    assert list(verdict.frequency) == [60.0, 80.0]
    core = MuscleCore(s, lockstep_sources=[], free_running_timeout_s=0.0)
    assert core.limits == limits
