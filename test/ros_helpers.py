"""What the tests that spin rclpy themselves share (test/ is on sys.path: see conftest.py)."""
import contextlib
import time
from typing import Callable, Iterator


def wait_for(predicate: Callable[[], bool], timeout_s: float, executor) -> bool:
    """Spin ``executor`` until ``predicate()`` holds or ``timeout_s`` (s) pass; return it."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.05)
    return True


def last_guard_counts(rec) -> dict:
    """Return key -> value of the latest stimulation-guard report on ``rec``'s /diagnostics.

    The guard's counts are totals: the latest report holds them all.
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message
    raw = rec.raw_messages('/diagnostics')
    assert raw.payloads, 'no diagnostics recorded'
    counts = {}
    for payload in raw.payloads:
        for status in deserialize_message(bytes(payload), DiagnosticArray).status:
            if status.name.endswith('stimulation guard'):
                counts = {kv.key: kv.value for kv in status.values}
    return counts


def tear_down(processes, executor, node, context) -> None:
    """End a test that ran programs beside its own node.

    Kill what still runs, then stop the executor, the node and the test's
    private rclpy context.
    """
    import rclpy
    for process in processes:
        if process.poll() is None:
            process.kill()
            process.communicate()
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=context)


@contextlib.contextmanager
def private_node(name: str) -> Iterator[tuple]:
    """(node, executor) on a private rclpy context of the test's own; all ended on exit."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(name, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


@contextlib.contextmanager
def node_on_private_context(node_class, name: str, **parameters) -> Iterator:
    """Yield a ``node_class`` node on a private rclpy context, ``parameters`` overridden.

    Node and context end on exit; the context also when the node refuses its parameters.
    """
    import rclpy
    from rclpy.parameter import Parameter
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = node_class(name, context=context, parameter_overrides=[
            Parameter(key, value=value) for key, value in parameters.items()])
        try:
            yield node
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
