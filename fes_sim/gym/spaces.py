"""What a task's agent sees and sets, as plain arrays: observations, actions, reward.

:class:`TaskSpaces` is shared by the Gymnasium environment and the ROS
controller node, so a policy sees the same observation vector in both and its
action becomes the same stimulation setting. No Gymnasium, no rclpy.

Observation (float64), in this order (``observation_names``):

- per free joint (the body's order): ``JOINT.angle`` (rad), ``JOINT.velocity`` (rad/s);
- ``target`` (rad): the controlled joint's target at the same time;
- with ``observe_muscles``, per muscle (scenario order): ``MUSCLE.force`` (N),
  ``MUSCLE.fatigue`` (1, fraction of the rested maximal force left).

Bounds (``observation_low``, ``observation_high``), generous on purpose [our
choice]: angles and target +-pi rad (no hinge of the body turns half a turn),
velocities +-100 rad/s (several times the fastest knee swing), forces -1 to
1e5 N (rounding below 0; no muscle reaches 100 kN), fatigue -1 to 2.

Action (float64), one value per channel of ``task.channels``: the pulse width
(s) or the intensity (A), by ``task.action``, in [0, the guard's limit of the
channel] (:class:`fes_sim.stimulation.guard.ChannelLimits`); a value outside is
clamped, as the guard clamps it. A channel with a value > 0 is on at
``task.frequency_hz`` with the task's fixed other field; 0 switches it off.

:class:`CyclingSpaces` lays out a cycling task (a scenario with a ``cycling``
block): the same action, and the observation

- ``crank.cos``, ``crank.sin`` (1): cos and sin of the crank angle (0 with the
  right crank arm pointing at the right hip, positive forward: docs/cycling.md);
- ``cadence`` (rpm): the crank's speed; ``target_cadence`` (rpm): the episode's;
- with ``observe_muscles``, per muscle ``MUSCLE.force`` (N), ``MUSCLE.fatigue`` (1).

Bounds: cos and sin [-1, 1], cadence and target +-600 rpm (ten turns a second,
several times any FES cadence) [our choice].
"""

import math
from typing import Sequence

import numpy as np

from fes_sim.gym.tasks import ACTIONS, CadenceTarget, Target, TaskConfig
from fes_sim.scenario import Scenario
from fes_sim.stimulation.guard import limits_of


class TaskSpaces:
    """The observation and action layout of ``task`` on ``scenario`` (module docstring).

    free_joint_names: the body's free joints in its state order
    (``Body.free_joint_names``). ValueError names a bad task field.
    """

    def __init__(self, task: TaskConfig, scenario: Scenario,
                 free_joint_names: Sequence[str]) -> None:
        self.task = task
        self.scenario = scenario
        self.free_joint_names = tuple(free_joint_names)
        if task.action not in ACTIONS:
            raise ValueError(f'task.action: must be one of {list(ACTIONS)}, got {task.action!r}')
        self._check_target()
        names = list(scenario.muscle_names)
        if not task.channels:
            raise ValueError('task.channels: name at least one muscle')
        if len(set(task.channels)) != len(task.channels):
            raise ValueError(f'task.channels: a channel named twice in {list(task.channels)}')
        for channel in task.channels:
            if channel not in names:
                raise ValueError(f'task.channels: {channel!r} is not a muscle of scenario '
                                 f'{scenario.name!r}; muscles: {names}')
        self.rows = np.array([names.index(c) for c in task.channels], dtype=np.int64)
        limits = limits_of(scenario.muscle_names, scenario.muscle_params)
        field = 'pw_max_s' if task.action == 'pulse_width' else 'i_max_a'
        self.action_high = np.array([getattr(limits[c], field) for c in task.channels])
        self.action_low = np.zeros(len(task.channels))
        fixed, fixed_name, fixed_field, unit = (
            (task.intensity_a, 'intensity_a', 'i_max_a', 'A') if task.action == 'pulse_width'
            else (task.pulse_width_s, 'pulse_width_s', 'pw_max_s', 's'))
        for channel in task.channels:
            top = getattr(limits[channel], fixed_field)
            if not (math.isfinite(fixed) and 0.0 <= fixed <= top):
                raise ValueError(f'task.{fixed_name}: {fixed!r} {unit} outside [0, {top:g}] of '
                                 f'channel {channel}')
            if not (math.isfinite(task.frequency_hz)
                    and 0.0 < task.frequency_hz <= limits[channel].f_max_hz):
                raise ValueError(f'task.frequency_hz: {task.frequency_hz!r} Hz outside '
                                 f'(0, {limits[channel].f_max_hz:g}] of channel {channel}')
        self.fixed = float(fixed)
        for key in ('control_period_s', 'duration_s', 'error_scale_rad'):
            value = getattr(task, key)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not math.isfinite(value) or value <= 0.0:
                raise ValueError(f'task.{key}: must be a positive number, got {value!r}')
        if not (math.isfinite(task.stimulation_cost) and task.stimulation_cost >= 0.0):
            raise ValueError(f'task.stimulation_cost: must be a number >= 0, '
                             f'got {task.stimulation_cost!r}')
        steps = task.control_period_s / scenario.step_s
        self.period_steps = int(round(steps))
        if self.period_steps < 1 or abs(steps - self.period_steps) > 1e-9 * steps:
            raise ValueError(f'task.control_period_s: {task.control_period_s!r} s must be a '
                             f'whole number of exchange steps ({scenario.step_s:g} s)')
        periods = task.duration_s / task.control_period_s
        self.episode_periods = int(round(periods))
        if self.episode_periods < 1 or abs(periods - self.episode_periods) > 1e-9 * periods:
            raise ValueError(f'task.duration_s: {task.duration_s!r} s must be a whole number '
                             f'of control periods ({task.control_period_s:g} s)')
        self._inverse_high_sq = 1.0 / self.action_high ** 2
        self._clipped = np.zeros(len(task.channels))
        self._layout_observation()

    def _check_target(self) -> None:
        """Raise ValueError unless the task's joint and target fit this layout."""
        task = self.task
        if not isinstance(task.target, Target):
            raise ValueError(f'task.target: a joint task needs a Target (mean_rad, '
                             f'amplitude_rad, period_s), got {task.target!r}')
        if task.joint not in self.free_joint_names:
            raise ValueError(f'task.joint: {task.joint!r} is not a free joint of scenario '
                             f'{self.scenario.name!r}; free: {list(self.free_joint_names)}')
        self.joint_index = self.free_joint_names.index(task.joint)

    def _muscle_observation(self, names: list, low: list, high: list) -> None:
        """Append each muscle's force and fatigue (with ``observe_muscles``) and set the bounds."""
        if self.task.observe_muscles:
            for m in self.scenario.muscle_names:
                names += [f'{m}.force', f'{m}.fatigue']
                low += [-1.0, -1.0]
                high += [1e5, 2.0]
        self.observation_names = tuple(names)
        self.observation_low, self.observation_high = np.array(low), np.array(high)

    def _layout_observation(self) -> None:
        observation = [f'{j}.{kind}' for j in self.free_joint_names
                       for kind in ('angle', 'velocity')] + ['target']
        bounds = {'angle': math.pi, 'velocity': 100.0, 'target': math.pi}
        low = [-bounds[n.rsplit('.', 1)[-1]] for n in observation]
        self._muscle_observation(observation, low, [-b for b in low])
        self._n_free = len(self.free_joint_names)

    @property
    def n_observation(self) -> int:
        return len(self.observation_names)

    def observation(self, q_free: np.ndarray, v_free: np.ndarray, t_s: float,
                    force: 'np.ndarray | None' = None,
                    fatigue: 'np.ndarray | None' = None) -> np.ndarray:
        """Return a new observation vector (module docstring).

        q_free (rad), v_free (rad/s): the free joints in the body's order; t_s (s):
        the time of the target; force (N), fatigue (1): every muscle's, read with
        ``observe_muscles``.
        """
        n = self._n_free
        obs = np.empty(len(self.observation_names))
        obs[0:2 * n:2] = q_free
        obs[1:2 * n:2] = v_free
        obs[2 * n] = self.task.target.at(t_s)
        if self.task.observe_muscles:
            obs[2 * n + 1::2] = force
            obs[2 * n + 2::2] = fatigue
        return obs

    def clip(self, action: 'np.ndarray | Sequence[float]') -> np.ndarray:
        """Return the action clamped to its bounds (a scratch array: the next call reuses it).

        ValueError if it has the wrong shape or a non-finite value.
        """
        a = np.asarray(action, dtype=float)
        if a.shape != self._clipped.shape:
            a = a.reshape(-1) if a.size == self._clipped.size else a
            if a.shape != self._clipped.shape:
                raise ValueError(f'action: must have shape {self._clipped.shape} (one value '
                                 f'per channel {list(self.task.channels)}), got {a.shape}')
        if not np.isfinite(a).all():
            raise ValueError(f'action: not finite: {a.tolist()} (channels '
                             f'{list(self.task.channels)})')
        return np.clip(a, self.action_low, self.action_high, out=self._clipped)

    def setting(self, clipped: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(pulse width s, intensity A, frequency Hz) per channel of a clamped action."""
        on = clipped > 0.0
        fixed = np.where(on, self.fixed, 0.0)
        values = (clipped, fixed) if self.task.action == 'pulse_width' else (fixed, clipped)
        return values[0], values[1], np.where(on, self.task.frequency_hz, 0.0)

    def apply(self, clipped: np.ndarray, pulse_width: np.ndarray, intensity: np.ndarray,
              frequency: np.ndarray) -> None:
        """Write the setting of a clamped action into per-muscle arrays (scenario order)."""
        pw, amp, freq = self.setting(clipped)
        rows = self.rows
        pulse_width[rows] = pw
        intensity[rows] = amp
        frequency[rows] = freq

    def command(self, action: 'np.ndarray | Sequence[float]'
                ) -> tuple[tuple[str, ...], list[float], list[float], list[float]]:
        """Return (channels, pulse widths s, intensities A, frequencies Hz) of an action.

        For a fes_sim_msgs/Stimulation message: the setting :meth:`apply` writes.
        """
        pw, amp, freq = self.setting(self.clip(action))
        return self.task.channels, pw.tolist(), amp.tolist(), freq.tolist()

    def reward(self, angle_rad: float, t_s: float, clipped: np.ndarray) -> tuple[float, float]:
        """(reward, tracking error rad) of one control period ending at t_s (tasks module)."""
        error = angle_rad - self.task.target.at(t_s)
        scaled = error / self.task.error_scale_rad
        cost = float(np.dot(clipped * clipped, self._inverse_high_sq))
        return -(scaled * scaled + self.task.stimulation_cost * cost), error


_RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
CADENCE_BOUND_RPM = 600.0


class CyclingSpaces(TaskSpaces):
    """The observation and action layout of a cycling task (module docstring).

    ``target_cadence_rpm``: the episode's target, set by the environment at reset.
    ValueError names a bad task field.
    """

    def __init__(self, task: TaskConfig, scenario: Scenario) -> None:
        if scenario.cycling is None:
            raise ValueError(f'task.scenario: {scenario.name!r} has no cycling block')
        super().__init__(task, scenario, ())
        scale = task.cadence_error_scale_rpm
        if isinstance(scale, bool) or not isinstance(scale, (int, float)) or \
                not math.isfinite(scale) or scale <= 0.0:
            raise ValueError(f'task.cadence_error_scale_rpm: must be a positive number, '
                             f'got {scale!r}')
        self.target_cadence_rpm = 0.5 * (task.target.low_rpm + task.target.high_rpm)

    def _check_target(self) -> None:
        task = self.task
        if not isinstance(task.target, CadenceTarget):
            raise ValueError(f'task.target: a cycling task needs a CadenceTarget (low_rpm, '
                             f'high_rpm), got {task.target!r}')
        task.target.check()
        if task.joint != 'crank':
            raise ValueError(f"task.joint: a cycling task controls the 'crank', got "
                             f'{task.joint!r}')
        self.joint_index = -1

    def _layout_observation(self) -> None:
        names = ['crank.cos', 'crank.sin', 'cadence', 'target_cadence']
        low = [-1.0, -1.0, -CADENCE_BOUND_RPM, -CADENCE_BOUND_RPM]
        self._muscle_observation(names, low, [-b for b in low])

    def draw_target(self, rng: np.random.Generator, given: 'float | None' = None) -> float:
        """Set and return the episode's target cadence (rpm): ``given``, else drawn from rng."""
        if given is None:
            self.target_cadence_rpm = float(rng.uniform(self.task.target.low_rpm,
                                                        self.task.target.high_rpm))
            return self.target_cadence_rpm
        if isinstance(given, bool) or not isinstance(given, (int, float)) or \
                not math.isfinite(given) or not 0.0 < given <= CADENCE_BOUND_RPM:
            raise ValueError(f"options['target_cadence_rpm']: must be a number in (0, "
                             f'{CADENCE_BOUND_RPM:g}] rpm, got {given!r}')
        self.target_cadence_rpm = float(given)
        return self.target_cadence_rpm

    def crank_observation(self, theta: float, omega: float,
                          force: 'np.ndarray | None' = None,
                          fatigue: 'np.ndarray | None' = None) -> np.ndarray:
        """Return a new observation vector at crank angle theta (rad) and speed omega (rad/s)."""
        obs = np.empty(len(self.observation_names))
        obs[0] = math.cos(theta)
        obs[1] = math.sin(theta)
        obs[2] = omega * _RPM_PER_RAD_S
        obs[3] = self.target_cadence_rpm
        if self.task.observe_muscles:
            obs[4::2] = force
            obs[5::2] = fatigue
        return obs

    def cadence_reward(self, omega: float, clipped: np.ndarray) -> tuple[float, float]:
        """(reward, cadence error rpm) of one control period ending at crank speed omega."""
        error = omega * _RPM_PER_RAD_S - self.target_cadence_rpm
        scaled = error / self.task.cadence_error_scale_rpm
        cost = float(np.dot(clipped * clipped, self._inverse_high_sq))
        return -(scaled * scaled + self.task.stimulation_cost * cost), error
