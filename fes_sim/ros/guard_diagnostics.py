"""The muscle node's stimulation-guard reports on ``diagnostics`` and in its log.

:class:`GuardDiagnostics` carries out what the pure
:class:`fes_sim.sim.lockstep.guard_reporter.GuardReporter` decides: it logs
the lines and publishes the counts as one ``diagnostic_msgs/DiagnosticStatus``
named ``<node>: stimulation guard``.
"""

from typing import Any, Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from fes_sim.ros.participant import FINAL_MATCH_WAIT_S
from fes_sim.ros.process import wait_until_matched, wall_time
from fes_sim.ros.topics import TOPIC_DIAGNOSTICS
from fes_sim.sim.lockstep.guard_reporter import GuardReporter, Level

_LEVELS = {Level.OK: DiagnosticStatus.OK, Level.WARN: DiagnosticStatus.WARN,
           Level.ERROR: DiagnosticStatus.ERROR}


class GuardDiagnostics:
    """Guard reports of ``node`` (a Participant); ``stamp()`` gives the (sec, nanosec) now."""

    def __init__(self, node: Any, counts: Callable[[], Any],
                 stamp: Callable[[], tuple[int, int]],
                 emg_counts: 'Callable[[], Any] | None' = None) -> None:
        self._node, self._counts, self._stamp = node, counts, stamp
        self._emg_counts = emg_counts
        self._array = DiagnosticArray()
        self._status = DiagnosticStatus(name=f'{node.get_name()}: stimulation guard',
                                        hardware_id=node.get_name())
        self._array.status = [self._status]
        # The EMG topics' counts (fes_sim.muscle.emg.stream.EmgCounts), when the node has
        # any: ERROR once a message was rejected, WARN once one was late or had a gap.
        self._emg_status = DiagnosticStatus(name=f'{node.get_name()}: EMG',
                                            hardware_id=node.get_name())
        if emg_counts is not None:
            self._array.status.append(self._emg_status)
        self.reporter = GuardReporter()
        self._pub = node.create_counted_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS, 10)

    def on_problem(self, source: str, verdict: Any) -> None:
        """Log a refused or clamped command as the reporter says; publish if due."""
        log, send = self.reporter.on_problem(source, verdict, wall_time())
        logger = self._node.get_logger()
        # One call site per severity: rclpy's logger refuses to change it at one.
        for line in log.lines if log is not None else ():
            if log.error:
                logger.error(line)
            else:
                logger.warning(line)
        if send:
            self.publish()

    def note_emg_problem(self) -> None:
        """Publish the counts after a rejected EMG message, at most as often as the guard's."""
        self.reporter.pending = True
        if self.reporter.report_due(wall_time()):
            self.publish()

    def after_step(self, switched_off: 'list[str]', t: float, timeout_s: float) -> None:
        """Publish a pending report when due; log and publish channels switched off."""
        if self.reporter.pending and self.reporter.report_due(wall_time()):
            self.publish()
        if switched_off:
            line = self.reporter.on_switched_off(switched_off, t)
            self._node.get_logger().warning(f'free-running command older than '
                                            f'{timeout_s:g} s: switched off {line}')
            self.publish()

    def final(self) -> None:
        """Publish the final report, once its subscribers are matched (discovery lags)."""
        wait_until_matched(self._pub, self._node, FINAL_MATCH_WAIT_S)
        self.publish()

    def publish(self) -> None:
        """Publish the guard's counts now."""
        report = self.reporter.status(self._counts(), wall_time())
        status = self._status
        status.level, status.message = _LEVELS[report.level], report.message
        status.values = [KeyValue(key=k, value=v) for k, v in report.values]
        if self._emg_counts is not None:
            emg = self._emg_counts()
            self._emg_status.level = (DiagnosticStatus.ERROR if emg.total_rejected else
                                      DiagnosticStatus.WARN if emg.late or emg.gaps else
                                      DiagnosticStatus.OK)
            self._emg_status.message = emg.last_problem or 'no problem'
            self._emg_status.values = [KeyValue(key=k, value=v) for k, v in emg.key_values()]
        self._array.header.stamp.sec, self._array.header.stamp.nanosec = self._stamp()
        self._pub.publish(self._array)
