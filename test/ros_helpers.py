"""What the tests that spin rclpy themselves share (test/ is on sys.path: see conftest.py)."""
import time
from typing import Callable


def wait_for(predicate: Callable[[], bool], timeout_s: float, executor) -> bool:
    """Spin ``executor`` until ``predicate()`` holds or ``timeout_s`` (s) pass; return it."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.05)
    return True
