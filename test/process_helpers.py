"""Running fes-sim as a user does (a process of its own) or in this process, and watching runs.

test/ is on sys.path (see conftest.py): ``from process_helpers import fes_sim``.
"""

import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time
from typing import Any, Optional

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config'
SWING_UP = CONFIG / 'swing_up.yaml'
EXTERNAL = CONFIG / 'external_control.yaml'
# The length of the session's recordings of the swing-up (test/system/conftest.py), s:
# past the first hamstring and quadriceps bursts (0.1-0.16 s).
SWING_UP_S = 0.4
# The command line a user types as ``fes-sim``, with this interpreter.
FES_SIM = (sys.executable, '-m', 'fes_sim.cli')
TIMEOUT_S = 300.0


def fes_sim(*args: Any, cwd: Path = REPO, timeout_s: float = TIMEOUT_S,
            env: Optional[dict] = None) -> subprocess.CompletedProcess:
    """Run ``fes-sim ARGS`` in a process of its own to its end; output captured as text."""
    return subprocess.run([*FES_SIM, *map(str, args)], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout_s, env=env)


def start(*args: Any, cwd: Path = REPO, env: Optional[dict] = None,
          **popen: Any) -> subprocess.Popen:
    """Start ``fes-sim ARGS`` in the background; stdout and stderr pipes of text unless given."""
    options = {'stdout': subprocess.PIPE, 'stderr': subprocess.PIPE, 'text': True, **popen}
    return subprocess.Popen([*FES_SIM, *map(str, args)], cwd=cwd, env=env, **options)


def finish(process: subprocess.Popen, timeout_s: float = TIMEOUT_S) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``process``; killed if it runs past ``timeout_s``."""
    try:
        out, err = process.communicate(timeout=timeout_s)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    return process.returncode, out, err


def finish_with_controller(run: subprocess.Popen, controller: subprocess.Popen,
                           timeout_s: float = TIMEOUT_S) -> str:
    """Wait for a run, then for the outside controller that drove it; return the run's stderr.

    Both must exit 0, the controller once it heard that the run is finished
    (no traceback); a controller still running is killed.
    """
    try:
        code, _, err = finish(run, timeout_s)
        assert code == 0, err
        controller_code, _, controller_err = finish(controller, 30)
    finally:
        if controller.poll() is None:
            controller.kill()
            controller.communicate()
    assert controller_code == 0, controller_err
    assert 'the run is finished' in controller_err and 'Traceback' not in controller_err
    return err


def in_process(capsys: Any, *argv: Any) -> tuple[int, str]:
    """(exit code, stderr) of ``fes-sim ARGV`` run in this process; no traceback on stderr.

    ``capsys`` (or ``capfd``, which also takes what rclpy's C code writes) is the
    test's capture fixture; stderr is what it captured since it was last read.
    """
    from fes_sim import cli
    code = cli.main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert 'Traceback' not in err, err
    return code, err


# ------------------------------------------------------------- a run under way

def children_of(pid: int) -> dict:
    """Node name -> pid of the direct children of ``pid`` (from /proc)."""
    out = {}
    try:
        text = Path(f'/proc/{pid}/task/{pid}/children').read_text()
    except OSError:
        return out
    for child in text.split():
        try:
            argv = Path(f'/proc/{child}/cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        for arg in argv:
            if arg.startswith(b'__node:='):
                out[arg[len(b'__node:='):].decode()] = int(child)
    return out


def running(pid: int) -> bool:
    """Whether ``pid`` is a live process (a zombie is not)."""
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return False
    return stat.rsplit(')', 1)[1].split()[0] != 'Z'


# The swing-up's nodes when recorded, each its own process, and its step (s).
NODES = ('stimulator', 'muscles', 'body', 'recorder', 'coordinator')
STEP_S = 1e-3
# The recorder of a real-time run closes a chunk every this much simulated time (s,
# --set recorder.flush_interval; by default 1 s), so that one is on disk moments
# after the first step.
FLUSH_INTERVAL_S = 0.05


class RealTimeRun:
    """``fes-sim run`` of the swing-up at real time in the background: its nodes, its end.

    Recorded to ``run.mcap`` in short chunks (FLUSH_INTERVAL_S), so that
    :meth:`wait_until_recording` returns a moment after the first step;
    ``duration_s`` long enough that the run is still going when a test stops it.
    """

    def __init__(self, tmp_path: Path, duration_s: float = 30.0,
                 single_process: bool = False) -> None:
        self.output = tmp_path / 'run.mcap'
        self.expected_nodes = 0 if single_process else len(NODES)
        self.stderr_path = tmp_path / 'stderr.txt'
        self._stderr = open(self.stderr_path, 'w')
        self.proc = start('run', SWING_UP, '--duration', duration_s, '--realtime-factor', '1',
                          '--output', self.output, '-q', '--set',
                          f'recorder.flush_interval={FLUSH_INTERVAL_S}',
                          *(['--single-process'] if single_process else []),
                          stdout=subprocess.DEVNULL, stderr=self._stderr)
        self.nodes: dict = {}

    def wait_until_recording(self, timeout_s: float = 60.0) -> None:
        """Return once every node is up and the file on disk holds joint states."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            assert self.proc.poll() is None, self.stderr()
            self.nodes.update(children_of(self.proc.pid))
            if len(self.nodes) == self.expected_nodes and self.output.exists() and \
                    self.output.stat().st_size > 0 and self._on_disk() > 0:
                return
            time.sleep(0.05)
        raise AssertionError(f'run not under way after {timeout_s} s:\n{self.stderr()}')

    def snapshot_count(self) -> int:
        """Joint states on disk right now (read as a cut file)."""
        from fes_sim.recording import Recording
        copy = self.output.with_name('snapshot.mcap')
        shutil.copyfile(self.output, copy)
        with Recording.open(copy) as rec:
            return len(rec.joint_states())

    def _on_disk(self) -> int:
        try:
            return self.snapshot_count()
        except ValueError:          # not one joint state yet (its topic is not there)
            return 0

    def wait_exit(self, limit_s: float) -> tuple[int, float]:
        """(exit code, seconds it took); fails if longer than ``limit_s``."""
        begin = time.monotonic()
        try:
            code = self.proc.wait(timeout=limit_s)
        except subprocess.TimeoutExpired:
            raise AssertionError(f'fes-sim run still running {limit_s} s after the signal:\n'
                                 f'{self.stderr()}') from None
        return code, time.monotonic() - begin

    def stderr(self) -> str:
        self._stderr.flush()
        return self.stderr_path.read_text()

    def pids(self) -> list:
        return [self.proc.pid, *self.nodes.values()]

    def assert_none_left(self) -> None:
        """No process of the run is left (the launcher has reaped its own; others by now)."""
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline and any(running(p) for p in self.pids()):
            time.sleep(0.05)
        left = {name: pid for name, pid in self.nodes.items() if running(pid)}
        assert not left, f'processes left behind: {left}'
        assert not running(self.proc.pid)

    def assert_recording(self, complete: bool, at_least: int) -> Any:
        """Check that the recording opens with the project's reader; return its joint-state times.

        Its joint and muscle states run 0, dt, 2 dt, ... (dt: the swing-up's 1 ms).
        """
        import numpy as np
        from fes_sim.recording import Recording
        with Recording.open(self.output) as rec:
            assert rec.complete is complete
            js = rec.joint_states()
            ms = rec.muscle_states()
            assert len(js) >= at_least > 0
            assert np.array_equal(np.round(js.t / STEP_S).astype(int), np.arange(len(js)))
            # Muscle states too, as far as they got: at a stop, or in the last chunk of
            # a cut file, the two topics may end a few steps apart (at most a window).
            assert np.array_equal(np.round(ms.t / STEP_S).astype(int), np.arange(len(ms)))
            assert abs(len(ms) - len(js)) <= 64 and np.all(np.isfinite(ms.f_c))
            assert np.all(np.isfinite(js.position))
            return js.t

    def interrupt(self, sig: int) -> int:
        """Send ``sig`` to ``fes-sim run`` once it records; return its exit code.

        Checked: it ends within 5 s without a traceback, leaves no process, and
        its recording is finalised with everything that was on disk.
        """
        self.wait_until_recording()
        on_disk = self.snapshot_count()
        self.proc.send_signal(sig)
        code, took = self.wait_exit(5.0)
        mode = '--single-process' if self.expected_nodes == 0 else 'separate processes'
        print(f'{signal.Signals(sig).name} ({mode}): fes-sim run ended {took:.2f} s after the '
              'signal')
        assert 'Traceback' not in self.stderr(), self.stderr()
        self.assert_none_left()
        self.assert_recording(complete=True, at_least=on_disk)
        return code

    def kill_node(self, victim: str) -> int:
        """SIGKILL the node ``victim`` once the run records; return the run's exit code.

        Checked: the run ends within 2 s, names the node and the signal without
        a traceback, leaves no process, and its recording is finalised with
        everything that was on disk.
        """
        self.wait_until_recording()
        on_disk = self.snapshot_count()
        os.kill(self.nodes[victim], signal.SIGKILL)
        code, took = self.wait_exit(2.0)
        print(f'SIGKILL {victim}: fes-sim run ended {took:.2f} s after the kill')
        err = self.stderr()
        assert f"node '{victim}'" in err and 'SIGKILL' in err, err
        assert 'Traceback' not in err, err
        self.assert_none_left()
        self.assert_recording(complete=True, at_least=on_disk)
        return code

    def cleanup(self) -> None:
        for pid in self.pids():
            if running(pid):
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass
        self._stderr.close()
