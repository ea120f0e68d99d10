"""Coordinator node: owns simulated time; permits steps, paces, detects stalls, ends the run.

It takes progress from ``fes/ack`` (and from the stamps of a lockstep controller's
``fes/stimulation``), asks :class:`fes_sim.sim.lockstep.run_control.RunControl` what is
due and publishes it on ``fes/permit``, ``/clock`` and ``fes/run_state``; RunControl
also answers the services ``fes/pause``, ``fes/resume``, ``fes/step`` and ``fes/reset``
(:class:`fes_sim.ros.coordinator_io.RunServices`). Protocol: docs/cosimulation.md.
"""

import sys
from typing import Any

from fes_sim_msgs.msg import RunState, StepAck, StepPermit, Stimulation
from rosgraph_msgs.msg import Clock

from fes_sim.ros.coordinator_io import DONE_WAIT_S, FAILED_DONE_WAIT_S, RunServices, RunStateOutput
from fes_sim.ros.fast_io import FastIO
from fes_sim.ros.node_parameters import COORDINATOR_PARAMETERS
from fes_sim.ros.params import declare_all
from fes_sim.ros.participant import (control_subscription, CountingPublisher, done_ack,
                                     PROGRESS_EVERY)
from fes_sim.ros.process import exit_process, run_node, RunNode, wall_time, write_stderr
from fes_sim.ros.qos import CLOCK_QOS, CONTROL_QOS, LOCKSTEP_QOS
from fes_sim.ros.run_plan import layout
from fes_sim.ros.topics import TOPIC_ACK, TOPIC_CLOCK, TOPIC_PERMIT, TOPIC_STIMULATION
from fes_sim.sim.lockstep.coordinator import CoordinatorCore, Phase
from fes_sim.sim.lockstep.run_control import RunControl, update_period_s
from fes_sim.sim.lockstep.run_report import RunReport, write_summary
from fes_sim.sim.lockstep.step_time import StepTime
from fes_sim.wire.messages import (clock_layout, header_of_cdr, Stamped, stamped_layout,
                                   STEP_PERMIT_FIELDS)


class CoordinatorNode(RunNode):
    """Simulated time of a lockstep co-simulation (module docstring)."""

    def __init__(self, node_name: str = 'coordinator', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        scenario = self.scenario
        plan = layout(scenario)[0].parameters
        p = declare_all(self, COORDINATOR_PARAMETERS, participants=plan['participants'],
                        external_participants=plan.get('external_participants', []))
        self._show_progress, self._summary_file = p.progress, p.summary_file
        self.step_time = StepTime(scenario.step_s)
        self.dt = scenario.step_s
        external = p.external_participants
        self.core = CoordinatorCore(
            [name for name in p.participants if name not in external],
            int(round((p.duration or scenario.duration_s) / self.dt)), external=external,
            window=p.window, realtime_factor=p.realtime_factor, timeout_s=p.timeout,
            startup_timeout_s=p.startup_timeout, start_paused=p.start_paused, now=wall_time())
        self._report = RunReport(self.core, self.dt, sys.stderr.isatty(), wall_time())
        self._control = RunControl(self.core, self._report, self.dt, clock_every=PROGRESS_EVERY,
                                   done_wait_s=DONE_WAIT_S, failed_done_wait_s=FAILED_DONE_WAIT_S)
        # Permits and /clock go out as CDR bytes (fes_sim.wire.messages).
        self._permit_bytes = stamped_layout(STEP_PERMIT_FIELDS, self.get_name())
        self._clock_bytes = clock_layout()
        FastIO.verify_clock()
        self._permit_pub = self.create_publisher(StepPermit, TOPIC_PERMIT, CONTROL_QOS)
        # At the end, the coordinator too reports what it published, for the recorder's check.
        self._clock_pub = self.create_publisher(Clock, TOPIC_CLOCK, CLOCK_QOS,
                                                publisher_class=CountingPublisher)
        self._ack_pub = self.create_publisher(StepAck, TOPIC_ACK, CONTROL_QOS)
        self._run_state = RunStateOutput(self)
        self._run_state_pub = self._run_state.publisher
        if external:
            # Lockstep controllers do not acknowledge: their outputs are their progress.
            self.create_subscription(Stimulation, TOPIC_STIMULATION, self._on_output,
                                     LOCKSTEP_QOS, raw=True)
        control_subscription(self, StepAck, TOPIC_ACK, self._on_ack)
        self._run_services = RunServices(self, self._control, restart=self._restart,
                                         update=self._update)
        self._timer = self.create_timer(update_period_s(self.dt, p.realtime_factor), self._update)
        self.get_logger().info(self._report.start_line(p.realtime_factor))
        self._publish_run_state()

    def _on_output(self, data: bytes) -> None:
        try:
            sec, nanosec, name = header_of_cdr(data)
        except ValueError:
            return
        k = self.step_time.step_of(sec, nanosec)
        if k is not None and self.core.on_output(name, k, wall_time()):
            self._update()

    def _on_ack(self, msg: Stamped) -> None:
        if self.core.on_ack(msg.frame_id, msg.kind, msg.epoch, int(msg.step), msg.message,
                            wall_time()):
            self._update()

    def _restart(self) -> None:
        self._send_permit(StepPermit.RESET, 0)
        self._publish_run_state()

    def _send_permit(self, command: int, k: int) -> None:
        sec, nanosec = self.step_time.stamp(k)
        self._permit_pub.publish(self._permit_bytes.pack(
            (sec, nanosec, self.core.epoch, k, self.dt, command)))
        self._control.permit_sent = wall_time()

    def _publish_run_state(self, state: str = '', message: str = '') -> None:
        """Publish the run's state on fes/run_state if it changed (stamped: the slowest's t)."""
        change = self._control.run_state_change(state, message)
        if change is not None:
            self._run_state.publish(*change, *self.step_time.stamp(self.core.slowest))

    def _update(self) -> None:
        now = wall_time()
        core = self.core
        if self._control.closing_since is not None:
            if self._control.closing_over(now, failed=self.exit_code != 0):
                self.finished = True
            return
        if self._control.permit_due(now):
            self._send_permit(StepPermit.ADVANCE, core.permit)
        self._publish_run_state()
        for k in self._control.clock_ticks():
            self._clock_pub.publish(self._clock_bytes.pack(self.step_time.stamp(k)))
        if core.phase == Phase.FAILED:
            self.exit_code = 1
            if not core.failed_to_start:
                self.get_logger().error(f'participant {core.failure[0]!r} failed: '
                                        f'{core.failure[1]}')
            print(self._control.failure_line(), file=sys.stderr, flush=True)
        if core.phase in (Phase.FINISHED, Phase.FAILED):
            self._close(now)
        elif self._show_progress:
            write_stderr(self._control.progress_text(now))

    def _close(self, now: float) -> None:
        self._publish_run_state()
        self._send_permit(StepPermit.DONE, self.core.permit)
        self._ack_pub.publish(done_ack(
            self.get_name(), self.core.epoch, self.core.slowest,
            *self.step_time.stamp(self.core.slowest),
            {p.topic_name: p.count for p in (self._clock_pub, self._run_state_pub)}))
        progress, line, summary = self._control.end(now, self._show_progress,
                                                    ok=self.exit_code == 0)
        write_stderr(progress)
        if line:
            self.get_logger().info(line)
        if self._summary_file:
            write_summary(self._summary_file, summary)

    def destroy_node(self) -> None:
        """Tell external nodes that the run failed if stopped before the end (SIGTERM, Ctrl-C)."""
        if self.core.phase not in (Phase.FINISHED, Phase.FAILED):
            self._publish_run_state(RunState.FAILED, 'the run was stopped before its end')
            self._run_state.flush()
        super().destroy_node()


# The node this module runs, for a run in one process (fes_sim.ros.single_process).
NODE_CLASS = CoordinatorNode


def main(args: 'list[str] | None' = None) -> int:
    return run_node(CoordinatorNode, 'coordinator', args, interrupted_code=130)


if __name__ == '__main__':
    exit_process(main())
