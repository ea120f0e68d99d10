"""``fes-sim play RUN.mcap [--rate R] [--topics T ...] [--loop]``: publish a recording again.

The recorded topics as recorded (same bytes, type and QoS) and ``/clock``
from the recorded log times, paced against the wall clock, by
:func:`fes_sim.ros.player.ros_replay` (which says how). With ``--live
[PORT]`` a Foxglove WebSocket server (:func:`fes_sim.ros.player.serve`)
serves the same messages as they play.

Exit codes: 0 played, 130 stopped by SIGINT (Ctrl-C), 143 by SIGTERM, 2 bad
usage or bad input (not MCAP, an unknown topic, a rate < 0, a corrupt
chunk), 1 other failure. A file cut off by a killed recorder plays up to its
last complete chunk, with a warning.
"""

import argparse
import math
from pathlib import Path
import signal
import sys

from fes_sim.exit_codes import INTERRUPTED, SUCCESS, TERMINATED
from fes_sim.recording.live_server import add_live_arguments, DRAIN_S, live_target
from fes_sim.recording.replay_plan import DEFAULT_WAIT_SUBSCRIBERS, DEFAULT_WAIT_TIMEOUT_S

DESCRIPTION = ('Publish a recording again: its topics as recorded (same bytes, type and QoS) '
               'and /clock from the recorded log times, paced against the wall clock.')
PROG = 'fes-sim play'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``fes-sim play`` to ``parser``."""
    parser.add_argument('recording', type=Path, help='the .mcap file (or its bag directory)')
    parser.add_argument('--rate', '-r', type=float, default=1.0,
                        help='speed against the wall clock: 1 real time (default), 2 twice '
                        'as fast, 0 as fast as possible')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC',
                        help='replay only these topics (default: all)')
    parser.add_argument('--loop', '-l', action='store_true',
                        help='start again at the end, until Ctrl-C')
    parser.add_argument('--wait-subscribers', type=int, default=None,
                        metavar='N', help='before the first message, wait until N nodes '
                        'subscribe to what is played and every subscription seen is matched '
                        f'(default {DEFAULT_WAIT_SUBSCRIBERS}, with --live 0; 0: start at once)')
    parser.add_argument('--wait-timeout', type=float, default=DEFAULT_WAIT_TIMEOUT_S,
                        metavar='S', help='longest wait for them (wall s), then play anyway '
                        f'(default {DEFAULT_WAIT_TIMEOUT_S:g})')
    parser.add_argument('--delay', type=float, default=0.0, metavar='S',
                        help='wall seconds to wait after that, before the first message '
                        '(default 0)')
    parser.add_argument('--quiet', '-q', action='store_true', help='no progress reports')
    add_live_arguments(parser, 'the recording as it plays (then the replay first waits, at '
                       'most --wait-timeout, for a Foxglove client)')


def run(args: argparse.Namespace) -> int:
    """Play the recording of ``args``; return the exit code.

    Ctrl-C before the player's own handlers are in place (opening the file)
    is a KeyboardInterrupt (:func:`fes_sim.exit_codes.run_command`).
    """
    from fes_sim.recording.reader import Recording
    from fes_sim.recording.replay_plan import check_rate, plan_replay
    from fes_sim.ros.player import ros_replay, serve, stop_on_signals
    check_rate(args.rate)
    if not math.isfinite(args.delay) or args.delay < 0:
        raise ValueError(f'--delay must be >= 0 (s), got {args.delay:g}')
    if args.wait_subscribers is None:
        args.wait_subscribers = 0 if args.live is not None else DEFAULT_WAIT_SUBSCRIBERS
    if args.wait_subscribers < 0:
        raise ValueError(f'--wait-subscribers must be >= 0, got {args.wait_subscribers}')
    if not math.isfinite(args.wait_timeout) or args.wait_timeout < 0:
        raise ValueError(f'--wait-timeout must be >= 0 (s), got {args.wait_timeout:g}')
    address = live_target(args)
    with Recording.open(args.recording) as recording:
        plan = plan_replay(recording, args.topics, args.rate, args.loop)
        for warning in plan.warnings:
            print(f'{PROG}: warning: {warning}', file=sys.stderr)
        pace = (f'{plan.rate:g}x real time, about {plan.wall_duration_s:.1f} s'
                if plan.rate > 0 else 'as fast as possible')
        # From here on (the plan line), SIGINT and SIGTERM stop the replay cleanly,
        # also while rclpy is still being imported and set up.
        stop, previous, received = stop_on_signals()
        live = None
        try:
            if address is not None:
                live = serve(recording, plan, address)
                print(f'{PROG}: Foxglove WebSocket server on {live.url}', file=sys.stderr,
                      flush=True)
            if not args.quiet:
                print(f'{PROG}: {plan.path}: {plan.message_count} messages on '
                      f'{len(plan.topics)} topics and /clock, {plan.duration_s:.2f} s '
                      f'recorded, {pace}{" per pass" if plan.loop else ""}',
                      file=sys.stderr, flush=True)
            stats = ros_replay(recording, plan, PROG, args.delay, args.quiet, stop,
                               args.wait_subscribers, args.wait_timeout, live)
        finally:
            if live is not None:
                if not stop.is_set():
                    stop.wait(DRAIN_S)      # the clients' queues drain first
                live.stop()
            for signum, handler in previous.items():
                signal.signal(signum, handler)
    how = 'stopped after' if stats.stopped else 'played'
    passes = f' in {stats.passes} passes' if plan.loop else ''
    print(f'{how} {stats.messages} messages and {stats.ticks} /clock ticks{passes} in '
          f'{stats.wall_s:.2f} s')
    if received:
        return INTERRUPTED if received[0] == signal.SIGINT else TERMINATED
    return SUCCESS
