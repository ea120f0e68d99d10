"""Every node of a run as its own process: start them, watch them, end them cleanly.

What a ROS launch file would do (ROS launch is not installable here): every
node as ``python -m <its module>`` with a generated parameter file
(:func:`run_processes`). The run ends when the coordinator ends it; a node
that exits early or a coordinator failure ends it with an error naming the
node. On Ctrl-C / SIGTERM every child is asked to stop (SIGTERM), and any
left after ``STOP_GRACE_S`` is killed; none outlives the launcher (children
also get SIGTERM if the launcher dies). No rclpy here: the children are the
ROS processes.
"""

import ctypes
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any, Mapping, Optional, Sequence

from fes_sim.recording.run_nodes import NodeSpec
from fes_sim.ros.run_plan import COORDINATOR, write_parameter_file

# Children still running this long after the end (or a stop request) are killed (s).
STOP_GRACE_S = 4.0
# After a failure (a node died): a node blocked in rclpy's C++ code (a DDS write to
# the peer that died, say) takes SIGTERM only when it returns; kill it sooner, so
# that the run ends within 2 s (docs/faults.md).
FAILED_STOP_GRACE_S = 1.5
_POLL_S = 0.05
_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """In the child, before exec: get SIGTERM when the launcher dies (Linux)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


def describe_exit(code: int) -> str:
    """Describe a child's return code: ``exit code N`` or ``signal NAME``."""
    if code < 0:
        try:
            return f'signal {signal.Signals(-code).name}'
        except ValueError:
            return f'signal {-code}'
    return f'exit code {code}'


class _Stop(Exception):
    pass


def _install_stop_handlers() -> dict:
    def handler(signum: int, frame: Any) -> None:
        raise _Stop(signum)
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        previous[sig] = signal.signal(sig, handler)
    return previous


def run_processes(scenario_path: Path, specs: Sequence[NodeSpec],
                  env: Optional[Mapping[str, str]] = None) -> int:
    """Each node in its own process; returns the exit code of the run."""
    workdir = Path(tempfile.mkdtemp(prefix='fes-sim-run-'))
    params = write_parameter_file(workdir / 'params.yaml', str(scenario_path), specs)
    children: dict[str, subprocess.Popen] = {}
    previous = _install_stop_handlers()
    code = 0
    try:
        try:
            # Participants first: the coordinator waits for them anyway.
            for spec in sorted(specs, key=lambda s: s.name == COORDINATOR):
                command = [sys.executable, '-m', spec.module, '--ros-args',
                           '-r', f'__node:={spec.name}', '--params-file', str(params)]
                children[spec.name] = subprocess.Popen(
                    command, env=dict(env) if env is not None else None,
                    start_new_session=True, preexec_fn=_die_with_parent)
            code = _watch(children)
            _stop_all(children, settle=code == 0,
                      grace_s=STOP_GRACE_S if code == 0 else FAILED_STOP_GRACE_S)
        except _Stop as stop:
            print(f'fes-sim run: {signal.Signals(stop.args[0]).name}: stopping every node',
                  file=sys.stderr, flush=True)
            code = 130 if stop.args[0] == signal.SIGINT else 143
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            _stop_all(children, settle=False)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for path in workdir.iterdir():
            path.unlink()
        workdir.rmdir()
    return code


def _watch(children: Mapping[str, subprocess.Popen]) -> int:
    coordinator = children[COORDINATOR]
    while True:
        for name, child in children.items():
            code = child.poll()
            # Exit code 0 is a participant that got the coordinator's DONE (or, if
            # not, the coordinator soon reports it as silent).
            if code is None or code == 0 or name == COORDINATOR:
                continue
            if coordinator.poll() is None:
                print(f'fes-sim run: error: node {name!r} ended before the run did '
                      f'({describe_exit(code)})', file=sys.stderr, flush=True)
                return 1
        code = coordinator.poll()
        if code is not None:
            if code < 0:
                print(f'fes-sim run: error: node {COORDINATOR!r} ended ({describe_exit(code)})',
                      file=sys.stderr, flush=True)
                return 1
            if code != 0:
                _report_stopped(children)
            return code
        time.sleep(_POLL_S)


def _report_stopped(children: Mapping[str, subprocess.Popen]) -> None:
    """Name the nodes stopped by a signal (SIGSTOP, Ctrl-Z).

    A stopped node can hold a DDS shared-memory lock that blocks others too,
    which then look silent as well.
    """
    for name, child in children.items():
        try:
            stat = Path(f'/proc/{child.pid}/stat').read_text()
        except OSError:
            continue
        if stat.rsplit(')', 1)[-1].split()[0] in ('T', 't'):
            print(f'fes-sim run: node {name!r} was stopped by a signal (SIGSTOP?)',
                  file=sys.stderr, flush=True)


def _stop_all(children: Mapping[str, subprocess.Popen], settle: bool,
              grace_s: float = STOP_GRACE_S) -> None:
    """Interrupt every node still running, then kill what is left after ``grace_s``.

    With ``settle``, a node first gets a moment to exit by itself.
    """
    deadline = time.monotonic() + grace_s
    # Participants that got the coordinator's DONE exit by themselves within moments.
    while settle and time.monotonic() < deadline - grace_s / 2 and \
            any(c.poll() is None for c in children.values()):
        time.sleep(_POLL_S)
    for child in children.values():
        if child.poll() is None:
            # rclpy turns SIGTERM into a clean shutdown (ExternalShutdownException
            # out of spin_once); SIGINT would raise KeyboardInterrupt anywhere.
            child.send_signal(signal.SIGTERM)
            child.send_signal(signal.SIGCONT)     # a stopped node handles it too
    while time.monotonic() < deadline and any(c.poll() is None for c in children.values()):
        time.sleep(_POLL_S)
    for name, child in children.items():
        if child.poll() is None:
            print(f'fes-sim run: node {name!r} did not stop; killed', file=sys.stderr)
            child.kill()
        child.wait()
