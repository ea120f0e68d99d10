"""Co-simulation speed against the cost of ROS messaging itself, all measured in one run.

Prints medians over repeats (these 2-core machines are noisy):

- rclpy round-trip time of a small message (std_msgs/Header, reliable, the
  lockstep QoS) between two processes (an echo node in a subprocess) and
  between two nodes of one process, both on EventsExecutors as the fes_sim
  nodes use;
- ``fes-sim run`` of the swing-up with every node in its own process, 1 ms
  exchange step: wall time per step and its ratio to the cross-process round
  trip (target: at most 1.5), without and with the recorder. Each repeat
  measures the round trip right before its runs; the ratio is the median of
  the repeats' ratios (load changes between repeats move both sides alike);
- ``fes-sim run --single-process``: real-time factor without and with the
  recorder (target: at least 10x), and the in-process engine's
  (fes_sim.sim.engine.run);
- recording overhead: wall time with the recorder / without, both layouts,
  on the runs above and on 20 s runs (target: at most 1.15);
- the multi-joint bodies and a ride: ``kick.yaml``, ``standing.yaml`` and
  ``cycling.yaml`` (1 s), every node its own process, with the recorder:
  real-time factor (target >= 1x);
- scaling: cost per step with 4, 16 and 64 muscles (engine, one process,
  separate processes; scenarios made by copying the swing-up's muscles), and
  with 1, 2 and 4 muscle nodes (separate processes).

Each co-simulated run is ``python -m fes_sim.cli run ... --summary`` in a
process of its own; its wall time per step is the coordinator's, from the first
permitted step to the end (start-up excluded). A run that fails or does not
end within RUN_TIMEOUT_S is stopped, left out of the medians and listed (with
the tail of its stderr) under ``failures``.

    .venv/bin/python bench/bench_cosim.py [--repeats N] [--json OUT.json]
"""

import argparse
import json
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any, Callable

from bench_cli import loopback_dds, write_json

# Loopback-only DDS unless the caller chose otherwise, on a domain of this benchmark's own.
REPO_ROOT = loopback_dds(179)

PING_TOPIC = 'bench_cosim/ping'
PONG_TOPIC = 'bench_cosim/pong'
TARGET_SINGLE_PROCESS_RTF = 10.0
TARGET_CROSS_PROCESS_RATIO = 1.5

# The echo node: every ping back as a pong, raw bytes, on an EventsExecutor.
ECHO = r"""
import sys
import threading
import rclpy
from rclpy.experimental import EventsExecutor
from std_msgs.msg import Header
from fes_sim.ros.qos import LOCKSTEP_QOS
rclpy.init()
node = rclpy.create_node('bench_cosim_echo')
pong = node.create_publisher(Header, sys.argv[2], LOCKSTEP_QOS)
node.create_subscription(Header, sys.argv[1], pong.publish, LOCKSTEP_QOS, raw=True)
executor = EventsExecutor()
executor.add_node(node)
closed = threading.Event()
threading.Thread(target=lambda: (sys.stdin.read(), closed.set()), daemon=True).start()
print('ready', flush=True)
while not closed.is_set():
    executor.spin_once(timeout_sec=0.1)
"""


def _median(values: list[float]) -> float:
    return float(statistics.median(values))


# ---------------------------------------------------------------- round trips

class _Pinger:
    """Publishes pings and spins until each pong is back; times each round trip."""

    def __init__(self, context: Any, executor: Any) -> None:
        from rclpy.serialization import serialize_message
        from std_msgs.msg import Header

        from fes_sim.ros.qos import LOCKSTEP_QOS
        import rclpy
        self.node = rclpy.create_node('bench_cosim_ping', context=context)
        self._pub = self.node.create_publisher(Header, PING_TOPIC, LOCKSTEP_QOS)
        self.node.create_subscription(Header, PONG_TOPIC, self._on_pong, LOCKSTEP_QOS, raw=True)
        self._data = serialize_message(Header(frame_id='ping'))
        self._executor = executor
        executor.add_node(self.node)
        self._back = 0

    def _on_pong(self, data: bytes) -> None:
        self._back += 1

    def wait_matched(self, timeout_s: float = 20.0) -> None:
        deadline = time.monotonic() + timeout_s
        while self._back == 0:
            if time.monotonic() > deadline:
                raise RuntimeError('bench_cosim: the echo node did not answer')
            if self._pub.get_subscription_count() > 0:
                self._pub.publish(self._data)
            self._executor.spin_once(timeout_sec=0.05)
        # Drain the answers to the probes.
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            self._executor.spin_once(timeout_sec=0.05)

    def round_trips(self, n: int) -> list[float]:
        """Measure the times of n round trips (s)."""
        times = []
        for _ in range(n):
            expected = self._back + 1
            start = time.perf_counter()
            self._pub.publish(self._data)
            while self._back < expected:
                self._executor.spin_once(timeout_sec=1.0)
            times.append(time.perf_counter() - start)
        return times


def rtt_cross_process(n: int, repeats: int) -> float:
    """Median round trip (s) to an echo node in another process."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    child = subprocess.Popen([sys.executable, '-c', ECHO, PING_TOPIC, PONG_TOPIC],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                             cwd=REPO_ROOT)
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        if child.stdout.readline().strip() != 'ready':
            raise RuntimeError('bench_cosim: the echo node did not start')
        pinger = _Pinger(context, EventsExecutor(context=context))
        pinger.wait_matched()
        pinger.round_trips(n // 5)    # warm-up
        return _median([_median(pinger.round_trips(n)) for _ in range(repeats)])
    finally:
        child.stdin.close()
        try:
            child.wait(timeout=5)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
        rclpy.try_shutdown(context=context)


def rtt_in_process(n: int, repeats: int) -> float:
    """Median round trip (s) between two nodes of this process on one EventsExecutor."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from std_msgs.msg import Header

    from fes_sim.ros.qos import LOCKSTEP_QOS
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        executor = EventsExecutor(context=context)
        echo = rclpy.create_node('bench_cosim_echo_local', context=context)
        pong = echo.create_publisher(Header, PONG_TOPIC, LOCKSTEP_QOS)
        echo.create_subscription(Header, PING_TOPIC, pong.publish, LOCKSTEP_QOS, raw=True)
        executor.add_node(echo)
        pinger = _Pinger(context, executor)
        pinger.wait_matched()
        pinger.round_trips(n // 5)
        return _median([_median(pinger.round_trips(n)) for _ in range(repeats)])
    finally:
        rclpy.try_shutdown(context=context)


# ---------------------------------------------------------------- co-simulation

def scenario_with_muscles(n: int, directory: Path, duration_s: float) -> Path:
    """Write the swing-up with n muscles (n a multiple of 4: copies of its four) as a file."""
    import yaml

    from fes_sim.files import config_dir
    if n % 4:
        raise ValueError(f'bench_cosim: muscle count must be a multiple of 4, got {n}')
    base = yaml.safe_load((config_dir() / 'swing_up.yaml').read_text())
    paths = yaml.safe_load((config_dir() / 'muscles.yaml').read_text())['muscles']
    muscles, geometry, copies = {}, {}, n // 4
    groups: dict[str, list[str]] = {'first': [], 'second': []}
    for name, spec in base['muscles'].items():
        for c in range(copies):
            copy = name if copies == 1 else f'{name}_{c:02d}'
            muscles[copy] = dict(spec)
            geometry[copy] = paths[name]
    protocol = dict(base['stimulation'][0])
    for key in groups:
        protocol[key] = [m for m in muscles if m.rsplit('_', 1)[0] in protocol[key]
                         or m in protocol[key]]
    data = {**base, 'name': f'swing_up_{n}_muscles', 'duration': duration_s,
            'muscles': muscles, 'geometry': {'muscles': geometry}, 'stimulation': [protocol]}
    path = directory / f'swing_up_{n}.yaml'
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    from fes_sim.scenario import load
    load(path)    # validate
    return path


# The recording overhead is measured again on runs this long (simulated s) [chosen: the
# recorder's start, its file process and first chunk, amortised as in a user's run].
LONG_DURATION_S = 20.0
# Shipped multi-joint scenarios also run across processes with the recorder, this long
# (simulated s) [chosen: past their start-up transients, a few seconds of wall time].
BODY_SCENARIOS = ('kick', 'standing', 'cycling')
BODY_DURATION_S = 1.0
# A run that has not ended this long after its start is stopped and counted as failed (s).
RUN_TIMEOUT_S = 120.0
# Runs that failed or hung: what they were and the tail of their stderr.
_FAILURES: list[dict[str, str]] = []


def cosim_us_per_step(scenario: Path, directory: Path, *, single_process: bool,
                      record: bool, muscle_nodes: int = 1,
                      duration_s: 'float | None' = None) -> float:
    """Wall time per exchange step (us) of one ``fes-sim run``, from its --summary.

    The run is its own process (``python -m fes_sim.cli run``), stopped after
    RUN_TIMEOUT_S; a failed or stopped run gives NaN and is listed in the
    figures' ``failures``.
    """
    summary = directory / 'summary.json'
    output = directory / 'run.mcap'
    log = directory / 'run.log'
    for path in (summary, output):
        if path.exists():
            path.unlink()
    command = [sys.executable, '-m', 'fes_sim.cli', 'run', str(scenario), '--quiet',
               '--summary', str(summary), '--muscle-nodes', str(muscle_nodes)]
    if single_process:
        command.append('--single-process')
    if record:
        command += ['--output', str(output)]
    if duration_s is not None:
        command += ['--duration', str(duration_s)]
    with open(log, 'w') as stderr:
        child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=stderr,
                                 cwd=REPO_ROOT, start_new_session=True)
        try:
            code = child.wait(timeout=RUN_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            child.terminate()     # fes-sim run stops its nodes
            try:
                child.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(child.pid, 9)
                child.wait()
            code = None
    data = json.loads(summary.read_text()) if summary.exists() else {}
    if code != 0 or data.get('status') != 'finished':
        what = ' '.join(command[3:])
        reason = (f'did not end within {RUN_TIMEOUT_S:g} s' if code is None
                  else f'exit code {code}: {data.get("failure", "")}')
        tail = log.read_text(errors='replace').splitlines()[-15:]
        _FAILURES.append({'run': what, 'reason': reason, 'stderr_tail': '\n'.join(tail)})
        print(f'bench_cosim: run failed ({reason}): {what}', file=sys.stderr, flush=True)
        return float('nan')
    return float(data['wall_per_step_us'])


# Every repeat of every figure, by label (the JSON's ``repeats``): on a loaded machine
# the spread says as much as the median.
_REPEATS: dict[str, list[float]] = {}


def repeated(function: Callable[[], float], repeats: int, label: str = '') -> float:
    """Median of the repeats that did not fail (NaN if every one did)."""
    values = [function() for _ in range(repeats)]
    if label:
        _REPEATS[label] = values
    good = [v for v in values if v == v]
    return _median(good) if good else float('nan')


def engine_us_per_step(scenario: Path, repeats: int) -> float:
    from fes_sim.scenario import load
    from fes_sim.sim import engine
    sc = load(scenario)
    engine.run(sc, duration_s=0.05)    # compile / load caches
    return repeated(lambda: sc.step_s / engine.run(sc).realtime_factor * 1e6, repeats,
                    f'{scenario.stem} engine')


def measure(repeats: int = 3, duration_s: float = 2.0, pings: int = 2000,
            say: Callable[[str], None] = print) -> dict[str, Any]:
    """Every figure of this benchmark (module docstring); times in us."""
    figures: dict[str, Any] = {}
    figures['rtt_in_process_us'] = rtt_in_process(pings, repeats) * 1e6
    with tempfile.TemporaryDirectory(prefix='bench-cosim-') as tmp:
        directory = Path(tmp)
        swing = {n: scenario_with_muscles(n, directory, duration_s) for n in (4, 16, 64)}
        base = swing[4]

        def run(scenario: Path = base, **options: Any) -> float:
            label = ' '.join([scenario.stem] + [f'{k}={v}' for k, v in sorted(options.items())])
            return repeated(lambda: cosim_us_per_step(scenario, directory, **options), repeats,
                            label)

        # The round trip and the runs it is compared with, in pairs: each repeat
        # measures the round trip right before its two runs, so a change of load
        # between repeats moves both sides of its ratio alike.
        pairs: dict[str, list[float]] = {'rtt': [], 'no_recorder': [], 'recorder': []}
        for _ in range(repeats):
            pairs['rtt'].append(rtt_cross_process(pings, 1) * 1e6)
            for key, record in (('no_recorder', False), ('recorder', True)):
                pairs[key].append(cosim_us_per_step(base, directory, single_process=False,
                                                    record=record))
        _REPEATS['rtt_cross_process_us'] = pairs['rtt']
        _REPEATS[f'{base.stem} record=False single_process=False'] = pairs['no_recorder']
        _REPEATS[f'{base.stem} record=True single_process=False'] = pairs['recorder']
        figures['rtt_cross_process_us'] = _median(pairs['rtt'])
        say(f'rclpy round trip, small message: across processes '
            f'{figures["rtt_cross_process_us"]:.0f} us, in one process '
            f'{figures["rtt_in_process_us"]:.0f} us')
        cross = {k: _median([v for v in pairs[k] if v == v] or [float('nan')])
                 for k in ('no_recorder', 'recorder')}
        figures['cross_process_us_per_step'] = cross
        # Median over the repeats of each run's ratio to its own round trip.
        figures['cross_process_ratio_to_rtt'] = {
            k: _median([v / r for v, r in zip(pairs[k], pairs['rtt']) if v == v]
                       or [float('nan')]) for k in cross}
        say(f'across processes, 1 ms step: {cross["no_recorder"]:.0f} us per step '
            f'({figures["cross_process_ratio_to_rtt"]["no_recorder"]:.2f} x RTT), with recorder '
            f'{cross["recorder"]:.0f} us ({figures["cross_process_ratio_to_rtt"]["recorder"]:.2f}'
            f' x RTT)')
        single = {'no_recorder': run(single_process=True, record=False),
                  'recorder': run(single_process=True, record=True)}
        figures['single_process_us_per_step'] = single
        step_s = 1e-3
        figures['single_process_rtf'] = {k: step_s / (v * 1e-6) for k, v in single.items()}
        engine = {n: engine_us_per_step(path, repeats) for n, path in swing.items()}
        figures['engine_rtf'] = step_s / (engine[4] * 1e-6)
        say(f'real-time factor: single process {figures["single_process_rtf"]["no_recorder"]:.1f}'
            f'x, with recorder {figures["single_process_rtf"]["recorder"]:.1f}x; in-process '
            f'engine {figures["engine_rtf"]:.0f}x')
        figures['recording_overhead'] = {
            'single_process': single['recorder'] / single['no_recorder'],
            'cross_process': cross['recorder'] / cross['no_recorder']}
        say(f'recording overhead (wall with / without recorder): single process '
            f'{figures["recording_overhead"]["single_process"]:.2f}, across processes '
            f'{figures["recording_overhead"]["cross_process"]:.2f}')
        # The same on runs as long as a user's, the recorder's start amortised: the
        # median over the repeats of each pair's ratio (each pair run back to back).
        long: dict[str, list[float]] = {'single_process': [], 'cross_process': []}
        for _ in range(repeats):
            for layout in long:
                without, with_recorder = (
                    cosim_us_per_step(base, directory, single_process=layout == 'single_process',
                                      record=record, duration_s=LONG_DURATION_S)
                    for record in (False, True))
                long[layout].append(with_recorder / without)
        figures['recording_overhead_long'] = {
            k: _median([v for v in ratios if v == v] or [float('nan')])
            for k, ratios in long.items()}
        _REPEATS['recording_overhead_long'] = long
        say(f'recording overhead, {LONG_DURATION_S:g} s runs: single process '
            f'{figures["recording_overhead_long"]["single_process"]:.2f}, across processes '
            f'{figures["recording_overhead_long"]["cross_process"]:.2f} (target <= 1.15)')
        muscles = {}
        for n, path in swing.items():
            muscles[n] = {'engine': engine[n],
                          'single_process': single['no_recorder'] if n == 4 else
                          run(path, single_process=True, record=False),
                          'cross_process': cross['no_recorder'] if n == 4 else
                          run(path, single_process=False, record=False)}
            say(f'{n:3d} muscles: us per step: engine {muscles[n]["engine"]:.1f}, single process '
                f'{muscles[n]["single_process"]:.0f}, across processes '
                f'{muscles[n]["cross_process"]:.0f}')
        figures['muscles_us_per_step'] = muscles
        nodes = {1: cross['no_recorder']}
        for count in (2, 4):
            nodes[count] = run(single_process=False, record=False, muscle_nodes=count)
        figures['muscle_nodes_us_per_step'] = nodes
        say('muscle nodes (across processes), us per step: '
            + ', '.join(f'{k}: {v:.0f}' for k, v in nodes.items()))
        # The multi-joint bodies, every node its own process, recorded (target >= 1x real
        # time, so that an outside controller can run against them at real time).
        from fes_sim.files import config_dir
        from fes_sim.scenario import load
        bodies = {}
        for name in BODY_SCENARIOS:
            path = config_dir() / f'{name}.yaml'
            us = run(path, single_process=False, record=True, duration_s=BODY_DURATION_S)
            bodies[name] = load(path).step_s / (us * 1e-6)
        figures['body_scenarios_rtf_recorded'] = bodies
        say('across processes with the recorder, real-time factor: '
            + ', '.join(f'{k} {v:.2f}x' for k, v in bodies.items()) + ' (target >= 1x)')
    figures['repeats'] = dict(_REPEATS)
    figures['failures'] = list(_FAILURES)
    if _FAILURES:
        say(f'{len(_FAILURES)} run(s) failed (left out of the medians): '
            + '; '.join(f'{f["run"]}: {f["reason"]}' for f in _FAILURES))
    figures['targets'] = {
        'single_process_rtf_min': TARGET_SINGLE_PROCESS_RTF,
        'single_process_met': figures['single_process_rtf']['no_recorder']
        >= TARGET_SINGLE_PROCESS_RTF,
        'cross_process_ratio_max': TARGET_CROSS_PROCESS_RATIO,
        'cross_process_met': figures['cross_process_ratio_to_rtt']['no_recorder']
        <= TARGET_CROSS_PROCESS_RATIO}
    return figures


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--duration', type=float, default=2.0,
                        help='simulated s of each co-simulated run')
    parser.add_argument('--json', help='write the figures to this JSON file')
    args = parser.parse_args()
    print(f'co-simulation speed, medians of {args.repeats} repeats')
    figures = measure(args.repeats, args.duration, say=lambda line: print(line, flush=True))
    t = figures['targets']
    print(f'--single-process >= {t["single_process_rtf_min"]:g}x real time: '
          f'{"met" if t["single_process_met"] else "NOT met"}; across processes <= '
          f'{t["cross_process_ratio_max"]:g} x RTT: '
          f'{"met" if t["cross_process_met"] else "NOT met"}')
    write_json(args.json, 'cosim', figures)
    return 0


if __name__ == '__main__':
    sys.exit(main())
