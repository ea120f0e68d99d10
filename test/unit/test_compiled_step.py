"""A body step passed to compiled loops: the loop calls it, and numba's cache keeps the loop."""

from dataclasses import replace
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from fes_sim.body.compiled_step import BodyStep
from fes_sim.body.dynamics import Body, BodyConfig, HINGE_STEP, hinge_step

# A module of its own (numba caches only functions defined in a file): a toy step, a loop
# that takes it, and a print of the loop's cache hits and misses and of its result.
LOOP_MODULE = textwrap.dedent("""
    import numpy as np
    from numba import njit

    from fes_sim.body.compiled_step import advance_body, BodyStep


    @njit(cache=True)
    def toy_step(q, v, tau, params, dt, substeps, rk4):
        return q + dt * v, v + dt * (tau - params[0] * q), 0


    @njit(cache=True)
    def loop(step, n, q, v, params, dt):
        tau = np.zeros(q.shape[0])
        for _ in range(n):
            q, v, err = advance_body(step, q, v, tau, params, dt, 1, True)
        return q, v


    q, v = loop(BodyStep('toy', toy_step), 100, np.ones(2), np.zeros(2), np.array([4.0]), 1e-3)
    print(sum(loop.stats.cache_hits.values()), sum(loop.stats.cache_misses.values()), q[0])
""")


def test_a_loop_taking_a_body_step_is_loaded_from_the_cache_by_the_next_process(tmp_path):
    (tmp_path / 'toy_loop.py').write_text(LOOP_MODULE, encoding='utf-8')
    env = {**os.environ, 'NUMBA_CACHE_DIR': str(tmp_path / 'cache'),
           'PYTHONPATH': os.pathsep.join([str(tmp_path), os.environ.get('PYTHONPATH', '')])}

    def run() -> list[str]:
        done = subprocess.run([sys.executable, '-c', 'import toy_loop'], env=env, check=True,
                              capture_output=True, text=True, timeout=300)
        return done.stdout.split()

    first, second = run(), run()
    assert first[:2] == ['0', '1']           # compiled, and written to the cache
    assert second[:2] == ['1', '0']          # loaded: the step's type is the same key
    assert first[2] == second[2] and float(first[2]) < 1.0   # the loop ran the step
    entries = list((tmp_path / 'cache').rglob('toy_loop.loop-*.nbc'))
    assert len(entries) == 1                 # one entry, not one per process


def test_a_body_step_called_from_python_runs_its_function():
    body = Body(BodyConfig(free_joints=('right_knee', 'left_knee')))
    q, v = body.initial_state()
    tau = np.array([3.0, -2.0])
    dynamics = body.compiled_dynamics
    assert dynamics.step is HINGE_STEP and dynamics.params is body.hinge_parameters
    got = HINGE_STEP(q, v, tau, dynamics.params, 1e-3, 2, True)
    expected = hinge_step(q, v, tau, body.hinge_parameters, 1e-3, 2, True)
    for a, b in zip(got, expected):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(body.step(q, v, tau)[0], hinge_step(
        q, v, tau, body.hinge_parameters, dynamics.dt_s, dynamics.substeps, dynamics.rk4)[0])


def test_a_body_without_independent_hinges_steps_with_the_tree_and_without_compiled_none():
    config = BodyConfig(free_joints=('right_knee',))
    assert Body(replace(config, hinge_fast_path=False)).compiled_dynamics.step.name == 'tree'
    assert Body(replace(config, free_flyer=True)).compiled_dynamics.step.name == 'tree'
    assert Body(replace(config, compiled=False)).compiled_dynamics is None


def test_a_step_name_names_one_function():
    with pytest.raises(ValueError, match="body step 'hinge': the name is taken"):
        BodyStep('hinge', lambda *args: args)
    assert BodyStep('hinge', hinge_step).function is hinge_step
