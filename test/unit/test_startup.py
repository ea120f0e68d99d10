"""The start of a run: its pace, and how long and for what the coordinator waits.

The startup timeout counts from when every participant is up (READY or
WAITING: loaded and compiled), never through the loading itself, and the
failure names what the participants wait for.
"""

from dataclasses import replace

import pytest

from fes_sim.files import config_dir
from fes_sim.ros.launcher import start_line
from fes_sim.ros.run_plan import COORDINATOR, default_realtime_factor, layout
from fes_sim.scenario import load
from fes_sim.scenario.external import from_mapping as external_from_mapping
from fes_sim.sim.lockstep.coordinator import CoordinatorCore, Phase
from fes_sim.sim.lockstep.step_time import STARTUP_TIMEOUT_S

DT = 1e-3
NODES = ['muscles', 'body', 'recorder']
WAITED = "publisher 'my_controller' on /fes/stimulation"


def scenario_with(external):
    sc = load(config_dir() / 'external_control.yaml')
    return replace(sc, external=external_from_mapping(external))


@pytest.mark.parametrize('external, factor', [
    ({'stimulator': False, 'mode': 'free_running'}, 1.0),    # free-running control only
    ({'stimulator': False, 'mode': 'lockstep'}, 0.0),        # a lockstep controller
    ({'stimulator': True, 'mode': 'free_running'}, 0.0),     # the scenario's protocol
])
def test_only_a_free_running_scenario_runs_at_real_time_by_default(external, factor):
    sc = scenario_with(external)
    assert default_realtime_factor(sc) == factor
    coordinator = layout(sc)[0]
    assert coordinator.name == COORDINATOR
    assert coordinator.parameters['realtime_factor'] == factor
    # An explicit factor, 0 included, is kept.
    assert layout(sc, realtime_factor=0.0)[0].parameters['realtime_factor'] == 0.0
    assert layout(sc, realtime_factor=2.0)[0].parameters['realtime_factor'] == 2.0


def test_shipped_scenarios_pace():
    assert default_realtime_factor(load(config_dir() / 'external_control.yaml')) == 1.0
    assert default_realtime_factor(load(config_dir() / 'swing_up.yaml')) == 0.0


def test_the_start_line_says_the_pace_and_why():
    sc = load(config_dir() / 'external_control.yaml')
    line = start_line(sc, layout(sc, duration_s=2.0), 'default')
    assert line.startswith('fes-sim run: external_control, 2 s simulated at real time (')
    assert 'free-running' in line and '--realtime-factor 0' in line
    assert 'as fast as possible (--realtime-factor)' in start_line(
        sc, layout(sc, realtime_factor=0.0), 'given')
    assert 'at 2x real time (as recorded)' in start_line(
        sc, layout(sc, realtime_factor=2.0), 'recorded')


def test_startup_timeout_counts_from_when_every_node_is_up():
    core = CoordinatorCore(NODES, 100, startup_timeout_s=2.0, load_timeout_s=120.0, now=0.0)
    # 30 s of loading and compiling (a cold numba cache, a loaded machine): no failure.
    for t in range(1, 31):
        core.on_waiting('recorder', 0, WAITED)
        core.update(float(t), DT)
    assert core.phase == Phase.STARTING and core.not_up() == ['muscles', 'body']
    core.on_waiting('muscles', 0, f'{WAITED}; joint state stamped t = 0 s')
    core.on_ready('body', 0)
    core.update(30.5, DT)                  # every node is up from here on
    core.update(32.4, DT)
    assert core.phase == Phase.STARTING
    core.update(32.6, DT)
    assert core.phase == Phase.FAILED and core.failed_to_start
    name, reason = core.failure
    assert reason == (f'waiting for {WAITED} (muscles, recorder wait for it); joint state '
                      'stamped t = 0 s (muscles waits for it) for 2 s after every node was up')


def test_a_node_that_never_comes_up_fails_the_start_after_the_load_timeout():
    core = CoordinatorCore(NODES, 100, startup_timeout_s=2.0, load_timeout_s=60.0, now=0.0)
    core.on_ready('muscles', 0)
    core.on_ready('recorder', 0)
    core.update(59.0, DT)
    assert core.phase == Phase.STARTING
    core.update(60.5, DT)
    assert core.phase == Phase.FAILED and core.failure[0] == 'body'
    assert "no word from 'body'" in core.failure[1]


def test_ready_after_waiting_starts_the_run():
    core = CoordinatorCore(NODES, 100, now=0.0)
    for name in NODES:
        core.on_waiting(name, 0, WAITED)
    core.update(1.0, DT)
    for name in NODES:
        core.on_ready(name, 0)
        core.on_output(name, 0, 2.0)
    core.update(2.0, DT)
    assert core.phase == Phase.RUNNING and not core.waiting
    assert STARTUP_TIMEOUT_S <= 10.0


def test_a_lockstep_controller_not_there_is_named():
    core = CoordinatorCore(['muscles', 'body'], 100, external=['ctl'], startup_timeout_s=1.0,
                           now=0.0)
    core.on_waiting('muscles', 0, "Stimulation of lockstep source 'ctl' stamped t = 0 s")
    core.on_ready('body', 0)
    core.update(0.5, DT)
    core.update(2.0, DT)
    assert core.phase == Phase.FAILED
    assert core.failure[1] == ("waiting for Stimulation of lockstep source 'ctl' stamped "
                               't = 0 s (muscles waits for it) for 1 s after every node was up')


def test_a_lockstep_controller_nobody_names_is_named_by_the_coordinator():
    core = CoordinatorCore(['muscles'], 100, external=['ctl'], startup_timeout_s=1.0, now=0.0)
    core.on_ready('muscles', 0)
    core.update(0.5, DT)
    core.update(2.0, DT)
    assert core.phase == Phase.FAILED
    assert "waiting for lockstep controller 'ctl' (its Stimulation stamped t = 0)" in \
        core.failure[1]


def test_the_recorder_core_and_the_muscle_core_name_the_same_missing_input():
    from fes_sim.sim.lockstep.cores import MuscleCore, RecorderCore
    sc = scenario_with({'stimulator': False, 'mode': 'lockstep', 'source': 'ctl'})
    muscles = MuscleCore(sc, lockstep_sources=['ctl'])
    recorder = RecorderCore(sc, lockstep_sources=['ctl'])
    assert muscles.missing_inputs() == ['joint state stamped t = 0 s',
                                        "Stimulation of lockstep source 'ctl' stamped t = 0 s"]
    assert recorder.missing_inputs() == ['joint state stamped t = 0 s',
                                         'muscle states stamped t = 0 s',
                                         "Stimulation of lockstep source 'ctl' stamped t = 0 s"]
    recorder.put_joint_state(0)
    recorder.put_stimulation('ctl', 0)
    assert recorder.missing_inputs() == ['muscle states stamped t = 0 s']
