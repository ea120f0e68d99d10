"""What the controller node computes from each joint state: the PID of its parameters, or a policy.

Pure logic, no rclpy: the node (:mod:`fes_sim.ros.nodes.controller`) hands
every joint state (stamp, names, positions, velocities) to one of these and
publishes what comes back.

- :class:`JointPid`: the example PID (:class:`fes_sim.stimulation.pid.StampedPid`) on
  one joint's angle, a new command for every new stamp.
- :class:`PolicyController`: a policy of a Gymnasium task (``policy`` parameter
  ``package.module:Factory``, :func:`fes_sim.gym.policy.load_policy`) on the task's
  observation (:class:`fes_sim.gym.spaces.TaskSpaces`), a new action every control
  period, held in between, so that a lockstep run gives the environment's setting
  at every step.

Both: a stamp earlier than the previous one means the simulation went back (a
reset): they start over. Past ``stop_after`` (s, simulated; 0 = never) the
command is None.
"""

from typing import Any, Optional, Sequence

import numpy as np

from fes_sim.body.dynamics import Body
from fes_sim.gym.policy import load_policy, reset_policy
from fes_sim.gym.spaces import TaskSpaces
from fes_sim.gym.tasks import task_config, TaskConfig
from fes_sim.scenario import Scenario
from fes_sim.sim.lockstep.controller import Command
from fes_sim.sim.lockstep.step_time import StepTime
from fes_sim.stimulation.pid import PidGains, PidStimulation, PidStimulationConfig, StampedPid

_NS_PER_S = 1_000_000_000


class _JointIndex:
    """Where named joints are in a JointState's arrays (cached per name list)."""

    def __init__(self, joints: Sequence[str]) -> None:
        self.joints = tuple(joints)
        self._names: Optional[list] = None
        self._rows: Optional[list[int]] = None

    def rows(self, names: Sequence[str]) -> Optional[list[int]]:
        """Rows of the joints in ``names``, or None if one is missing."""
        if self._names is None or list(names) != self._names:
            self._names = list(names)
            self._rows = [self._names.index(j) if j in self._names else -1
                          for j in self.joints]
        return None if -1 in self._rows else self._rows


class JointPid:
    """The PID of the node's parameters on one joint's angle."""

    def __init__(self, pid: StampedPid) -> None:
        self.pid = pid
        self._index = _JointIndex([pid.pid.config.joint])

    def describe(self) -> str:
        cfg = self.pid.pid.config
        return f'{cfg.joint} to {cfg.target_rad:g} rad with {cfg.flexor} / {cfg.extensor}'

    def observes(self, names: Sequence[str], positions: Sequence[float],
                 velocities: Sequence[float]) -> bool:
        """Whether a joint state has the angle this needs."""
        rows = self._index.rows(names)
        return rows is not None and rows[0] < len(positions)

    def reset(self) -> None:
        self.pid.reset()

    def is_repeat(self, stamp_ns: int) -> bool:
        return self.pid.is_repeat(stamp_ns)

    def command(self, stamp_ns: int, names: Sequence[str], positions: Sequence[float],
                velocities: Sequence[float]) -> Optional[Command]:
        """Return the command for a joint state that :meth:`observes` accepted (or None)."""
        return self.pid.command(stamp_ns, positions[self._index.rows(names)[0]])


class PolicyController:
    """A task's policy on the joint states of a run of the task's scenario (module docstring).

    ValueError if the task does not fit the scenario, or observes what joint
    states do not carry (muscle states).
    """

    def __init__(self, scenario: Scenario, task: TaskConfig, policy: Any,
                 stop_after_s: float = 0.0, name: str = '') -> None:
        if task.observe_muscles:
            raise ValueError('controller: the task observes muscle states; the controller '
                             'node reads joint states only (observe_muscles: false)')
        self.spaces = TaskSpaces(task, scenario, Body(scenario.body).free_joint_names)
        self.policy = policy
        self.name = name
        self.stop_after_s = stop_after_s
        self._index = _JointIndex(self.spaces.free_joint_names)
        self._period_ns = int(round(task.control_period_s * _NS_PER_S))
        self._half_step_ns = int(round(scenario.step_s * _NS_PER_S / 2))
        self._step_time = StepTime(scenario.step_s)
        self._step_ns = scenario.step_s * _NS_PER_S
        self.reset()

    @classmethod
    def from_spec(cls, scenario: Scenario, task_id: str, spec: str,
                  stop_after_s: float = 0.0) -> 'PolicyController':
        """Build the policy 'package.module:Factory' on the registered task ``task_id``."""
        task = task_config(task_id)
        controller = cls(scenario, task, None, stop_after_s, spec)
        controller.policy = load_policy(spec, controller.spaces)
        return controller

    def describe(self) -> str:
        task = self.spaces.task
        return (f'policy {self.name} on {task.joint}, {task.action} of '
                f'{", ".join(task.channels)} every {task.control_period_s * 1e3:g} ms')

    def observes(self, names: Sequence[str], positions: Sequence[float],
                 velocities: Sequence[float]) -> bool:
        """Whether a joint state has every free joint's angle and velocity."""
        rows = self._index.rows(names)
        return rows is not None and max(rows) < min(len(positions), len(velocities))

    def reset(self) -> None:
        if self.policy is not None:
            reset_policy(self.policy)
        self.last_ns: Optional[int] = None
        self._action_ns: Optional[int] = None
        self._held: Optional[Command] = None

    def is_repeat(self, stamp_ns: int) -> bool:
        return self.last_ns is not None and stamp_ns == self.last_ns

    def command(self, stamp_ns: int, names: Sequence[str], positions: Sequence[float],
                velocities: Sequence[float]) -> Optional[Command]:
        """Return the held command, or a new one if a control period has passed since it.

        ValueError (naming the time) if the policy fails or gives a bad action.
        """
        if self.last_ns is not None and stamp_ns < self.last_ns:
            self.reset()
        self.last_ns = stamp_ns
        if self.stop_after_s > 0.0 and stamp_ns / _NS_PER_S >= self.stop_after_s:
            return None
        if self._held is None or stamp_ns - self._action_ns >= self._period_ns - \
                self._half_step_ns:
            # The time of the step as the engine (and so the environment) computes it.
            t_s = self._step_time.t(int(round(stamp_ns / self._step_ns)))
            rows = self._index.rows(names)
            q = np.array([positions[r] for r in rows], dtype=float)
            v = np.array([velocities[r] for r in rows], dtype=float)
            try:
                self._held = self.spaces.command(self.policy(self.spaces.observation(q, v, t_s)))
            except Exception as err:    # noqa: B902 (a user's policy may raise anything)
                raise ValueError(f'controller: policy {self.name} failed at t = {t_s:.3f} s: '
                                 f'{type(err).__name__}: {err}') from None
            self._action_ns = stamp_ns
        return self._held


def make_controller(scenario: Scenario, p: Any) -> 'JointPid | PolicyController':
    """Build the node's controller from its parameters ``p`` (policy, task, the PID's)."""
    if p.policy:
        return PolicyController.from_spec(scenario, p.task, p.policy, p.stop_after)
    config = PidStimulationConfig(
        joint=p.joint, target_rad=p.target, flexor=p.flexor_channel,
        extensor=p.extensor_channel, pw_max_s=p.pulse_width_max, intensity_a=p.intensity,
        frequency_hz=p.frequency, gains=PidGains(kp=p.kp, ki=p.ki, kd=p.kd))
    for channel in (config.flexor, config.extensor):
        if channel not in scenario.muscle_names:
            raise ValueError(f'controller: channel {channel!r} is not a scenario muscle')
    return JointPid(StampedPid(PidStimulation(config), p.stop_after))
