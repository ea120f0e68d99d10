"""Muscle node: muscles of any model family, driven by ``fes/stimulation``, stretched by joints.

Owns the muscles of its ``muscles`` parameter (default all of the
scenario's); several instances, each with its own list and node name, can
share a scenario. Step k needs the joint state stamped t_k (from
``body_node``) and one Stimulation stamped t_k from each of
``stimulation_sources``; Stimulation from any other node is free-running:
its stamp is not used, it holds from the next step boundary after it
arrives, and a channel whose latest command was applied more than
``free_running_timeout`` simulated seconds ago is switched off. Every message
passes the stimulation guard (:mod:`fes_sim.stimulation.guard`) first; its counts go
to ``diagnostics``. Publishes ``fes_sim_msgs/MuscleStates`` stamped t_k+1
on ``fes/muscle_states``.

A muscle whose voluntary drive names a topic (``voluntary: {topic: NAME}``)
takes raw EMG from ``fes_sim_msgs/Emg`` on NAME, free-running
(:mod:`fes_sim.muscle.emg.stream`: checked, filtered with kept state, stale
after ``free_running_timeout``); rejected messages are logged and counted in
a second ``diagnostics`` status, ``<node>: EMG``.

With an ``m_wave`` block in the scenario it also publishes the M-wave its
muscles' pulses evoke (:class:`fes_sim.sim.mwave.MWaveStream`, the numbers of
:func:`fes_sim.sim.mwave.evoked_emg` of the engine's run): every
:data:`MWAVE_BLOCK_STEPS` steps and at the end, on ``fes/mwave`` a
``fes_sim_msgs/Emg`` of the waveform (mV, artefacts blanked, at ``rate_hz``)
and on ``fes/mwave/p2p`` one of each step's latest pulse peak-to-peak
amplitude (mV, at 1/step Hz).
"""

from typing import Any

from fes_sim_msgs.msg import Emg, MuscleStates, Stimulation
from sensor_msgs.msg import JointState

from fes_sim.body.urdf import JOINT_NAMES
from fes_sim.ros.fast_io import FastIO, LayoutReader, muscle_states_layout, sender_of
from fes_sim.ros.guard_diagnostics import GuardDiagnostics
from fes_sim.ros.node_parameters import MUSCLES_PARAMETERS
from fes_sim.ros.params import declare_all
from fes_sim.ros.participant import Participant
from fes_sim.ros.process import exit_process, publisher_waits, run_node
from fes_sim.ros.qos import EMG_QOS, LOCKSTEP_QOS, MAX_WINDOW
from fes_sim.ros.topics import (JOINT_FIELDS, MUSCLE_FIELDS, STIMULATION_FIELDS,
                                TOPIC_JOINT_STATES, TOPIC_MUSCLE_STATES, TOPIC_MWAVE,
                                TOPIC_MWAVE_P2P, TOPIC_STIMULATION)
from fes_sim.sim.lockstep.cores import MuscleCore
from fes_sim.sim.lockstep.ride import RIDE_JOINT_NAMES
from fes_sim.sim.lockstep.step_time import StepTime
from fes_sim.wire.fields import MODEL_STATE_VALUE

_POSITION_VELOCITY = JOINT_FIELDS[:2]
# M-wave blocks go out every this many steps [chosen: 20 ms at 1 ms steps, an EMG
# amplifier's 50 Hz blocks].
MWAVE_BLOCK_STEPS = 20


class MuscleNode(Participant):
    """A set of muscles in the lockstep co-simulation."""

    def __init__(self, node_name: str = 'muscles', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        scenario = self.scenario
        p = declare_all(self, MUSCLES_PARAMETERS, muscles=scenario.muscle_names,
                        stimulation_sources=scenario.external.lockstep_sources,
                        free_running_timeout=scenario.external.timeout_s)
        self._body_node = p.body_node
        self._wait_for = p.wait_for_publishers
        self.step_time = StepTime(scenario.step_s)
        self.core = MuscleCore(scenario, p.muscles, p.stimulation_sources,
                               p.free_running_timeout, max_ahead_steps=MAX_WINDOW)
        # Muscle states go out as preallocated CDR bytes, joint states come in as bytes
        # read in place (fes_sim.ros.fast_io): the signals, one row each, are a view
        # spanning the arrays of the outgoing bytes, the model states a view of
        # state_value, written by each step's call.
        self._out = muscle_states_layout(self.get_name(), self.core.names,
                                         self.core.model_state_labels)
        self.core.bind_signals(self._out.block(MUSCLE_FIELDS), self._out.view(MODEL_STATE_VALUE))
        # A ride's joint state has the crank after the 36 joints: the muscles read those.
        self._n_joints = len(JOINT_NAMES)
        self._joints_in = FastIO(JointState, self._body_node,
                                 RIDE_JOINT_NAMES if scenario.cycling is not None
                                 else JOINT_NAMES, JOINT_FIELDS).layout()
        # The step's compiled code for views of message bytes loads now, not in the run.
        self.core.warm_up(self._joints_in.read_block(bytes(self._joints_in.template),
                                                     _POSITION_VELOCITY)[:, :self._n_joints],
                          self._out.scratch_block(MUSCLE_FIELDS),
                          self._out.scratch_view(MODEL_STATE_VALUE))
        self._lockstep_sources = frozenset(self.core.sources)
        self._emg_topics = self.core.emg_topics()
        self._guard = GuardDiagnostics(self, lambda: self.core.counts,
                                       lambda: self.step_time.stamp(self.core.k),
                                       (lambda: self.core.emg.counts) if self._emg_topics
                                       else None)
        self._pub = self.create_counted_publisher(MuscleStates, TOPIC_MUSCLE_STATES,
                                                  LOCKSTEP_QOS)
        self.create_subscription(JointState, TOPIC_JOINT_STATES, self._on_joint_state,
                                 LOCKSTEP_QOS, raw=True)
        # Stimulation comes in as bytes, read in place for the layouts seen before.
        self._stimulation_reader = LayoutReader(Stimulation, 'channel', STIMULATION_FIELDS,
                                                STIMULATION_FIELDS)
        self._stimulation_sub = self.create_subscription(Stimulation, TOPIC_STIMULATION,
                                                         self._on_stimulation, LOCKSTEP_QOS,
                                                         raw=True)
        self._mwave_pubs = None
        if self.core.mwave is not None:
            self._mwave_pubs = (self.create_counted_publisher(Emg, TOPIC_MWAVE, LOCKSTEP_QOS),
                                self.create_counted_publisher(Emg, TOPIC_MWAVE_P2P,
                                                              LOCKSTEP_QOS))
        # Raw EMG of the muscles' topic drives: free-running, deserialized as messages.
        for topic in self._emg_topics:
            self.create_subscription(Emg, topic, lambda msg, topic=topic: self._on_emg(topic, msg),
                                     EMG_QOS)
        self.get_logger().info(
            f'muscles {list(self.core.names)}; waiting every step for stimulation from '
            f'{list(self.core.sources) or "nobody"}; free-running timeout '
            f'{self.core.timeout_s:g} s'
            + (f'; starts once {self._wait_for} publish stimulation' if self._wait_for else '')
            + (f'; EMG from {self._emg_topics}' if self._emg_topics else ''))
        self.start()

    def subscriptions_matched(self) -> bool:
        """READY waits until the stimulation subscription matched every ``wait_for_publishers``.

        Matched, not only shown in the graph: what a controller sends before
        is lost. Also every other publisher there whose QoS it can match.
        """
        return not self._wait_for or \
            not publisher_waits(self, self._stimulation_sub, self._wait_for)

    def waiting_for(self, inputs_ready: bool) -> list[str]:
        """List the inputs stamped t_0 not in yet, the ``wait_for_publishers`` not matched."""
        missing = [] if inputs_ready else self.core.missing_inputs()
        missing += publisher_waits(self, self._stimulation_sub, self._wait_for)
        return missing or super().waiting_for(inputs_ready)

    def publish_output(self) -> None:
        self.publish_stamped(self._pub, self._out)

    def after_step(self) -> None:
        self._guard.after_step(self.core.switched_off, (self.core.k - 1) * self.step_time.dt,
                               self.core.timeout_s)
        if self._mwave_pubs is not None and self.core.k % MWAVE_BLOCK_STEPS == 0:
            self._publish_mwave(False)

    def on_done(self) -> None:
        if self._mwave_pubs is not None:
            self._publish_mwave(True)
        # The final report is the only one of most runs.
        self._guard.final()

    def _publish_mwave(self, final: bool) -> None:
        i_a, wave, row_a, rows = self.core.mwave_blocks(final)
        rate = self.core.mwave.params.rate_hz
        for pub, first, block, rate_hz in ((self._mwave_pubs[0], i_a, wave, rate),
                                           (self._mwave_pubs[1], row_a, rows,
                                            1.0 / self.step_time.dt)):
            msg = Emg()
            stamp_ns = int(round(first / rate_hz * 1e9))
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
            msg.header.frame_id = self.get_name()
            msg.name = list(self.core.names)
            msg.sampling_rate = float(rate_hz)
            msg.first_sample = int(first)
            msg.samples_per_muscle = int(block.shape[0])
            msg.samples = block.T.ravel().tolist()
            pub.publish(msg)

    def _on_joint_state(self, data: bytes) -> None:
        read = self._joints_in.read_stamped(data, _POSITION_VELOCITY)
        if read is None:
            # Not the body's 36 joints in JOINT_NAMES order: from another sender, ignored.
            if sender_of(data) == self._body_node:
                self.fail(f'joint state from {self._body_node!r}: not the position and '
                          'velocity of every joint in the order of fes_sim.body.urdf.JOINT_NAMES'
                          + (' then the crank' if self.scenario.cycling is not None else ''))
            return
        sec, nanosec, joints = read
        joints = joints[:, :self._n_joints]
        k = self.step_time.step_of(sec, nanosec)
        if k is None:
            self.fail(f'joint state stamp {sec}.{nanosec:09d} s is not on a step boundary')
            return
        self.core.put_joint_state(k, joints)
        self.inputs_changed()

    def _on_stimulation(self, data: bytes) -> None:
        try:
            source, sec, nanosec, channels, (pulse_width, intensity, frequency) = \
                self._stimulation_reader.read(data)
        except ValueError as err:
            self.get_logger().warning(f'stimulation dropped: {err}', throttle_duration_sec=5.0)
            return
        k = self.step_time.step_of(sec, nanosec)
        verdict = self.core.put_stimulation(source, k, channels, pulse_width, intensity,
                                            frequency)
        if not verdict.accepted or verdict.clamped:
            self._guard.on_problem(source, verdict)
        if source in self._lockstep_sources:
            self.inputs_changed()

    def _on_emg(self, topic: str, msg: Any) -> None:
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        verdict = self.core.put_emg(topic, stamp, list(msg.name), float(msg.sampling_rate),
                                    int(msg.first_sample), int(msg.samples_per_muscle),
                                    msg.samples, msg.header.frame_id)
        if not verdict.accepted:
            self.get_logger().error(f'EMG on {topic} from {msg.header.frame_id!r} rejected: '
                                    f'{verdict.reason}', throttle_duration_sec=1.0)
            self._guard.note_emg_problem()
        elif verdict.notes:
            self.get_logger().warning(f'EMG on {topic}: {verdict.notes[-1]}',
                                      throttle_duration_sec=1.0)


# The node this module runs, for a run in one process (fes_sim.ros.single_process).
NODE_CLASS = MuscleNode


def main(args: 'list[str] | None' = None) -> int:
    return run_node(MuscleNode, 'muscles', args)


if __name__ == '__main__':
    exit_process(main())
