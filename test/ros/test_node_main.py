"""A node's main() (fes_sim.ros.process.run_node) never ends with a traceback.

Bad parameters are one line and exit code 2; any other exception, raised while
the node is built or in a callback while it spins, is a bug: one line naming the
node, the exception and where it was raised, exit code 1. Its clean-up is told
the exit code first: the one its watchdog ends the process with should it hang.
"""
import subprocess
import sys

import pytest

NODE = """
import sys
from rclpy.node import Node
from fes_sim.ros import process


class Broken(Node):
    def __init__(self):
        super().__init__('broken')
        self.finished = False
        self.exit_code = 0
        if sys.argv[1] == 'build':
            raise RuntimeError('no model for this body')
        if sys.argv[1] == 'parameter':
            raise ValueError('parameter tf_rate: -1.0 is below the minimum 0.0')
        self.create_timer(0.01, self.on_timer)

    def on_timer(self):
        if sys.argv[1].startswith('done'):
            self.exit_code = int(sys.argv[1][4:])
            self.finished = True
            return
        [][1]


def clean_up(*args, exit_code, **kwargs):
    print(f'clean-up told exit code {exit_code}', file=sys.stderr)  # its watchdog's code
    real_clean_up(*args, exit_code=exit_code, **kwargs)


real_clean_up = process.clean_up
process.clean_up = clean_up
process.exit_process(process.run_node(Broken, 'broken', None))
"""


@pytest.mark.parametrize('when, code, line', [
    ('build', 1, 'broken: error: unexpected RuntimeError: no model for this body'),
    ('spin', 1, 'broken: error: unexpected IndexError: list index out of range'),
    ('parameter', 2, 'broken: error: parameter tf_rate: -1.0 is below the minimum 0.0'),
])
def test_an_exception_in_a_node_is_one_line_naming_the_node(when, code, line):
    run = subprocess.run([sys.executable, '-c', NODE, when], capture_output=True, text=True,
                         timeout=60)
    assert run.returncode == code, run.stderr
    assert 'Traceback' not in run.stderr, run.stderr
    errors = [x for x in run.stderr.splitlines() if 'error' in x]
    assert len(errors) == 1, run.stderr
    assert errors[0].startswith(line), run.stderr
    if code == 1:
        assert errors[0].endswith('in __init__)' if when == 'build' else 'in on_timer)')
    assert f'clean-up told exit code {code}' in run.stderr


@pytest.mark.parametrize('code', [0, 5])
def test_a_node_that_finishes_ends_with_its_exit_code_known_to_its_clean_up(code):
    run = subprocess.run([sys.executable, '-c', NODE, f'done{code}'], capture_output=True,
                         text=True, timeout=60)
    assert run.returncode == code, run.stderr
    assert f'clean-up told exit code {code}' in run.stderr
