"""The end of a node process cannot hang: clean_up's watchdog (fes_sim.ros.process).

A clean-up that hangs ends the process with the exit code its caller was
about to return, after every thread's stack and one line saying so; the hang
holds the GIL (a C call through ctypes.PyDLL), as Fast DDS's busy wait in
destroy_participant does.
"""
import subprocess
import sys
import time

import pytest

HANGING = """
import ctypes
import sys
from fes_sim.ros import process
process.CLEANUP_TIMEOUT_S = 0.5
if sys.argv[2] == 'no timer':
    process.arm_exit = lambda *args: None

class HangingExecutor:
    def shutdown(self):
        ctypes.PyDLL(None).sleep(60)    # a cleanup that never returns, holding the GIL

print('printed before', end='')        # in Python's buffer: flushed before the watchdog
if sys.argv[1] == 'default':
    process.clean_up(HangingExecutor(), [])
else:
    process.clean_up(HangingExecutor(), [], exit_code=int(sys.argv[1]), name='node_x')
print('not reached')
"""


def run_script(*args):
    start = time.monotonic()
    run = subprocess.run([sys.executable, '-c', *args], capture_output=True, text=True,
                         timeout=30)
    assert time.monotonic() - start < 20
    return run


@pytest.mark.parametrize('code', [0, 3])
def test_a_hanging_cleanup_ends_the_process_with_its_exit_code_and_stacks(code):
    run = run_script(HANGING, str(code), 'timer')
    assert run.returncode == code, run.stderr
    assert run.stdout == 'printed before'
    assert 'Timeout' in run.stderr and 'shutdown' in run.stderr    # the hung frame, named
    assert run.stderr.splitlines()[-1] == (
        'node_x: clean-up hung for 0.5 s (the stacks above): '
        f'the process ends with exit code {code}'), run.stderr


def test_a_hanging_cleanup_ends_with_exit_code_1_unless_given_one():
    run = run_script(HANGING, 'default', 'timer')
    assert run.returncode == 1, run.stderr
    assert run.stderr.splitlines()[-1].startswith('fes_sim: clean-up hung'), run.stderr


def test_without_the_native_exit_faulthandler_ends_the_process_with_exit_code_1():
    run = run_script(HANGING, '0', 'no timer')
    assert run.returncode == 1, run.stderr
    assert run.stdout == 'printed before'
    assert 'Timeout' in run.stderr and 'shutdown' in run.stderr
    assert 'clean-up hung' not in run.stderr


def test_a_normal_cleanup_leaves_no_watchdog_behind():
    code = ('import sys, time\n'
            'from fes_sim.ros import process\n'
            'process.CLEANUP_TIMEOUT_S = 0.5\n'
            'process.clean_up(None, [], exit_code=0)\n'
            "time.sleep(1.5); print('still here')\n"
            'sys.exit(4)\n')
    run = run_script(code)
    assert run.returncode == 4, run.stderr
    assert run.stdout.strip() == 'still here'
    assert run.stderr == ''


def test_a_cleanup_done_after_the_stacks_but_before_the_exit_goes_on():
    code = ('import sys, time\n'
            'from fes_sim.ros import process\n'
            'process.CLEANUP_TIMEOUT_S = 0.5\n'
            'process.HUNG_EXIT_DELAY_S = 2.0\n'
            'class SlowExecutor:\n'
            '    def shutdown(self):\n'
            '        time.sleep(1.0)\n'
            'process.clean_up(SlowExecutor(), [], exit_code=0)\n'
            "time.sleep(2.5); print('still here')\n"
            'sys.exit(5)\n')
    run = run_script(code)
    assert run.returncode == 5, run.stderr
    assert run.stdout.strip() == 'still here'
    assert 'Timeout' in run.stderr and 'clean-up hung' not in run.stderr


def test_a_cancelled_exit_timer_keeps_no_buffer():
    from fes_sim.ros import native_exit
    kept = len(native_exit._KEPT)
    timer = native_exit.arm_exit(60.0, 99, 'test_clean_up: the exit timer was not cancelled\n')
    if timer is None:
        pytest.skip('no native exit timer here')
    timer.cancel()
    timer.cancel()
    assert len(native_exit._KEPT) == kept
