"""A node process: ROS up, spin until the run is over, signals, clean up, exit."""

import os
from pathlib import Path
import signal
import sys
import time
from typing import Any, Optional, Sequence

from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node
from rclpy.publisher import Publisher

from fes_sim.exit_codes import BAD_INPUT, FAILED
from fes_sim.ros.dds import apply_localhost_defaults
from fes_sim.ros.native_exit import arm_exit
from fes_sim.ros.params import declare_scenario
from fes_sim.scenario import Scenario


class RunNode(Node):
    """A node of the run, with its scenario.

    :func:`run_node` spins it until ``finished``, then exits with
    ``exit_code``; ``scenario`` is its ``scenario`` parameter, loaded.
    """

    def __init__(self, node_name: str, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.finished = False
        self.exit_code = 0
        self.scenario: Scenario = declare_scenario(self)


# How often a node's spin loop checks whether its run is over or a SIGTERM came (s, wall).
FINISH_CHECK_S = 0.025


def spin_until_finished(executor: Executor, nodes: Sequence[Any]) -> None:
    """Spin until one of ``nodes`` sets ``finished`` (the coordinator) or every one has.

    A node without ``finished`` (a plain rclpy Node; a :class:`RunNode` has
    it) never finishes: it spins until a signal or an exception.

    The callbacks run in the executor's own loop (spin_until_future_complete),
    not one spin_once per message from Python; a wall timer on the first node
    ends the loop once the run is over or a SIGTERM came (within
    FINISH_CHECK_S), and the loop also returns every 0.1 s (the EventsExecutor's
    spin() does not return on SIGINT or SIGTERM in this rclpy). SIGTERM (how
    ``fes-sim run`` stops its nodes) raises ExternalShutdownException here,
    between callbacks, with the context still valid: rclpy's own handler would
    shut the context down under a running callback, whose next publish then
    fails ("publisher's context is invalid"). The handler only takes note
    (:func:`_request_stop`): an exception raised in a signal handler while
    rclpy's C++ code runs Python aborts the process.
    """
    context = executor.context
    previous = signal.signal(signal.SIGTERM, _request_stop)
    try:
        try:
            spin_until(executor, nodes[0], lambda: bool(_stop_requested) or all(
                getattr(n, 'finished', False) for n in nodes))
        except RuntimeError:
            if context.ok():
                raise
            raise ExternalShutdownException() from None
    finally:
        if previous is not _request_stop:
            signal.signal(signal.SIGTERM, previous if previous is not None else signal.SIG_DFL)
    if _stop_requested:
        raise ExternalShutdownException()


def spin_until(executor: Executor, node: Node, done: Any) -> None:
    """Run ``executor``'s callbacks in its own loop until ``done()`` is true.

    A wall timer on ``node`` checks ``done()`` every FINISH_CHECK_S and ends
    spin_until_future_complete; the loop also returns to Python every 0.1 s
    (signals are taken there) and ends when the context does.
    """
    from rclpy.task import Future
    context = executor.context
    over = Future()

    def check() -> None:
        if done() and not over.done():
            over.set_result(True)
    timer = node.create_timer(FINISH_CHECK_S, check)
    try:
        while context.ok() and not done():
            executor.spin_until_future_complete(over, timeout_sec=0.1)
    finally:
        if context.ok():
            node.destroy_timer(timer)


# SIGTERMs received by this process (see spin_until_finished and init_ros).
_stop_requested: list[int] = []


def _request_stop(signum: int, frame: Any) -> None:
    _stop_requested.append(signum)


def exit_process(code: int) -> None:
    """End a node process with ``code`` once its main() has cleaned up (``python -m``).

    Skips the interpreter's teardown of numba, Pinocchio and scipy, which takes
    up to a second on these machines, so that a run that stops ends in time.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def wait_until_matched(publisher: Publisher, node: Node, timeout_s: float) -> bool:
    """Wait until ``publisher`` has matched every subscriber ``node``'s graph shows.

    Sleeps at most ``timeout_s`` (wall); returns whether it has.
    """
    deadline = wall_time() + timeout_s
    while publisher.get_subscription_count() < node.count_subscribers(publisher.topic_name):
        if wall_time() >= deadline:
            return False
        time.sleep(0.005)
    return True


def matchable_publishers(node: Node, subscription: Any) -> list[tuple[str, str]]:
    """(node name, problem) of each publisher the graph shows on ``subscription``'s topic.

    problem: '' when ``subscription`` can match it, else why its QoS cannot be
    (rclpy's ``qos_check_compatible``).
    """
    from rclpy.qos import qos_check_compatible, QoSCompatibility
    out = []
    for info in node.get_publishers_info_by_topic(subscription.topic_name):
        verdict, reason = qos_check_compatible(info.qos_profile, subscription.qos_profile)
        out.append((info.node_name, reason.strip() if verdict == QoSCompatibility.ERROR else ''))
    return out


def publisher_waits(node: Node, subscription: Any, wait_for: Sequence[str]) -> list[str]:
    """List what ``subscription`` waits for from the nodes ``wait_for``, in words.

    ``publisher 'X' on /topic`` while the graph shows no publisher of node X
    there, with the reason when its QoS cannot match, and ``... to be
    matched`` while the subscription has not matched every publisher it can
    (the graph may show a publisher a second or more before that, on a
    loaded machine, and what it sends until then is lost).
    """
    topic = subscription.topic_name
    shown = matchable_publishers(node, subscription)
    waits = []
    for name in wait_for:
        problems = [problem for n, problem in shown if n == name]
        if not problems:
            waits.append(f'publisher {name!r} on {topic}')
        elif all(problems):
            waits.append(f'publisher {name!r} on {topic} ({problems[0]})')
    if not waits and wait_for and \
            subscription.get_publisher_count() < sum(1 for _, p in shown if not p):
        waits = [f'publisher {name!r} on {topic} to be matched' for name in wait_for]
    return waits


def write_stderr(text: str) -> None:
    """Write ``text`` (if any) on stderr at once: progress lines redrawn in place."""
    if text:
        sys.stderr.write(text)
        sys.stderr.flush()


def wall_time() -> float:
    """Wall clock for pacing and timeouts (s, monotonic)."""
    return time.monotonic()


def init_ros(args: 'list[str] | None', name: str) -> None:
    """rclpy.init(args) with fes_sim's loopback-only DDS defaults first (fes_sim.ros.dds)."""
    import rclpy
    try:
        apply_localhost_defaults()
    except ValueError as err:
        print(f'{name}: error: {err}', file=sys.stderr)
        raise SystemExit(2) from None
    rclpy.init(args=args)
    # A SIGTERM while the node is being built is taken when it spins
    # (spin_until_finished): rclpy's own handler would shut the context down
    # under the node's __init__, whose next rcl call then fails with a traceback.
    signal.signal(signal.SIGTERM, _request_stop)


def describe_unexpected(err: BaseException) -> str:
    """Describe an exception nothing expected in one line.

    Its type, its message and where it was raised (the innermost frame
    outside the installed packages: fes_sim's own code).
    """
    installed = tuple({os.path.join(p, '') for p in (sys.prefix, sys.base_prefix)})
    where = None
    tb = err.__traceback__
    while tb is not None:
        code = tb.tb_frame.f_code
        if where is None or not code.co_filename.startswith(installed):
            parts = Path(code.co_filename).parts
            package = [i for i, part in enumerate(parts) if part == 'fes_sim']
            shown = os.sep.join(parts[package[-1]:]) if package else code.co_filename
            where = f'{shown}:{tb.tb_lineno} in {code.co_name}'
        tb = tb.tb_next
    message = ' '.join(str(err).split())
    return (f'unexpected {type(err).__name__}' + (f': {message}' if message else '')
            + (f' ({where})' if where else ''))


def run_node(factory: Any, name: str, args: 'list[str] | None', *,
             errors: tuple = (ValueError,), interrupted_code: Optional[int] = None) -> int:
    """Run a node's main(): ROS up (fes_sim's DDS defaults), spin until finished, clean up.

    factory() builds the node; ``errors`` it raises for bad parameters end the
    process with exit code 2 and one line naming the node. Any other exception,
    while building or spinning, is a bug: one line naming the node, the
    exception and where it was raised (:func:`describe_unexpected`), exit code
    1, never a traceback. Ctrl-C or SIGTERM ends it quietly with
    ``interrupted_code`` (default: the node's own exit code). Returns the exit
    code, which is also the one the process ends with should its clean-up hang
    (:func:`clean_up`).
    """
    from rclpy.experimental import EventsExecutor
    init_ros(args, name)
    node = None
    executor = None
    code = FAILED       # the exit code, known before clean_up (its watchdog ends with it)
    try:
        try:
            node = factory()
        except errors as err:
            print(f'{name}: error: {err}', file=sys.stderr)
            code = BAD_INPUT
            return code
        executor = EventsExecutor()
        executor.add_node(node)
        spin_until_finished(executor, [node])
        code = node.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        if interrupted_code is not None:
            code = interrupted_code
        elif node is not None:
            code = node.exit_code
    except Exception as err:  # noqa: B902 (a bug in the node: reported in one line)
        print(f'{name}: error: {describe_unexpected(err)}', file=sys.stderr)
        code = FAILED
    finally:
        clean_up(executor, [node] if node is not None else [], exit_code=code, name=name)
    return code


# The end of a process's ROS (clean_up) that takes longer than this (s, wall) is cut
# short: Fast DDS can busy-wait in destroy_participant for good (holding the GIL,
# so that no Python code, signal handler or SIGTERM can end it).
CLEANUP_TIMEOUT_S = 5.0
# The watchdog's exit comes this long (s, wall) after its dump of the stacks, which
# takes milliseconds, so that the dump is whole.
HUNG_EXIT_DELAY_S = 0.2


def clean_up(executor: Optional[Executor], nodes: Sequence[Node], context: Any = None, *,
             exit_code: int = FAILED, name: str = 'fes_sim') -> None:
    """Shut ``executor`` down, destroy ``nodes``, shut the context down.

    The executor's callbacks are detached first. Should that hang, a native
    watchdog (no GIL needed) prints every thread's stack on stderr after
    CLEANUP_TIMEOUT_S (faulthandler: ``Timeout (0:00:05)!`` and the stacks),
    then, HUNG_EXIT_DELAY_S later, one line ``NAME: clean-up hung ...: the
    process ends with exit code N`` and ends the process with ``exit_code``:
    the code the caller was about to return, so that a run that went well
    does not fail for its teardown. Python's buffers are flushed before it is
    armed (that exit skips them). Where that exit timer does not exist
    (:func:`fes_sim.ros.native_exit.arm_exit`: Linux with glibc on x86-64 or
    aarch64 only), faulthandler ends the process after the stacks, with exit
    code 1 whatever ``exit_code``, and no line.
    """
    import faulthandler
    import rclpy
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:
                stream.flush()
        except (OSError, ValueError):       # a closed pipe or file: nothing to keep
            pass
    timer = arm_exit(CLEANUP_TIMEOUT_S + HUNG_EXIT_DELAY_S, exit_code,
                     f'{name}: clean-up hung for {CLEANUP_TIMEOUT_S:g} s (the stacks above): '
                     f'the process ends with exit code {exit_code}\n')
    faulthandler.dump_traceback_later(CLEANUP_TIMEOUT_S, exit=timer is None)
    try:
        if executor is not None:
            executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    finally:
        faulthandler.cancel_dump_traceback_later()
        if timer is not None:
            timer.cancel()
