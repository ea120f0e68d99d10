"""Policies: observation in, action out, the same in the environment and the ROS node.

A policy is any callable ``policy(observation) -> action`` (NumPy arrays as
:class:`fes_sim.gym.spaces.TaskSpaces` lays them out); if it has ``reset()``,
that is called at the start of every episode (and when a co-simulation goes
back in time). A policy is named by ``package.module:Factory``;
``Factory(spaces, **kwargs)`` gets the task's :class:`TaskSpaces` and returns the
policy, so a controller learned in the environment can drive the ROS
co-simulation (``controller.policy``, docs/gym.md). :class:`PidPolicy` is the
baseline of the knee tasks, :class:`CrankPatternPolicy` that of the cycling
task; :func:`evaluate_policy` runs one on a registered knee task.
"""

from dataclasses import dataclass
import importlib
import math
from typing import Any, Callable, Mapping, Optional, Sequence

import numpy as np

from fes_sim.gym.spaces import TaskSpaces
from fes_sim.stimulation.pid import PidGains, PidStimulation, PidStimulationConfig

Policy = Callable[[np.ndarray], Any]

# Gains by the task's action, at a 20 ms control period on the lower_limb.yaml knee
# muscles: tuned by us, the best return of a grid over kp, ki, kd (seed 0;
# docs/gym.md gives the grids) on fes_sim/KneeTracking-v0 (pulse width) and
# fes_sim/KneeHold-v0 (intensity). The output is a pulse width (s) either way.
TASK_GAINS = {'pulse_width': PidGains(kp=1e-4, ki=3e-3, kd=1e-4),
              'intensity': PidGains(kp=1e-4, ki=3e-4, kd=3e-5)}


class PidPolicy:
    """The PID of :mod:`fes_sim.stimulation.pid` on the task's joint, as a policy.

    u = kp e + ki integral(e) + kd de/dt with e = target - angle (rad, from the
    observation), dt the task's control period; u > 0 drives the ``flexors``, u < 0
    the ``extensors``, clamped to pw_max_s. The action of a channel is its pulse
    width (s), or on an intensity task the same fraction of the channel's largest
    intensity (|u| / pw_max_s of its upper bound). gains: default those of
    :data:`TASK_GAINS` for the task's action; kp, ki, kd override them (scalars,
    for sweeps).
    """

    def __init__(self, spaces: TaskSpaces, gains: Optional[PidGains] = None,
                 flexors: Sequence[str] = ('right_hamstrings',),
                 extensors: Sequence[str] = ('right_vasti', 'right_rectus_femoris'),
                 pw_max_s: float = PidStimulationConfig.pw_max_s,
                 kp: Optional[float] = None, ki: Optional[float] = None,
                 kd: Optional[float] = None) -> None:
        task = spaces.task
        gains = TASK_GAINS[task.action] if gains is None else gains
        gains = PidGains(kp=gains.kp if kp is None else float(kp),
                         ki=gains.ki if ki is None else float(ki),
                         kd=gains.kd if kd is None else float(kd))
        for name in ('kp', 'ki', 'kd'):
            if not math.isfinite(getattr(gains, name)):
                raise ValueError(f'policy: PID gain {name} must be finite, '
                                 f'got {getattr(gains, name)!r}')
        channels = list(task.channels)
        for group, names in (('flexors', flexors), ('extensors', extensors)):
            if not names:
                raise ValueError(f'policy: PID {group}: name at least one channel')
            for name in names:
                if name not in channels:
                    raise ValueError(f'policy: PID {group}: {name!r} is not a channel of the '
                                     f'task; channels: {channels}')
        self._flexors = np.array([channels.index(n) for n in flexors], dtype=np.int64)
        self._extensors = np.array([channels.index(n) for n in extensors], dtype=np.int64)
        self._pid = PidStimulation(PidStimulationConfig(
            joint=task.joint, flexor=flexors[0], extensor=extensors[0], pw_max_s=pw_max_s,
            intensity_a=task.intensity_a, frequency_hz=task.frequency_hz, gains=gains))
        # Pulse width (s) to action: 1 on a pulse-width task, else a fraction of the bound.
        self._scale = np.ones(len(channels)) if task.action == 'pulse_width' else \
            spaces.action_high / pw_max_s
        names = spaces.observation_names
        self._angle = names.index(f'{task.joint}.angle')
        self._target = names.index('target')
        self._dt = task.control_period_s
        self._first = True

    def reset(self) -> None:
        self._pid.reset()
        self._first = True

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        self._pid.command(float(observation[self._angle]), 0.0 if self._first else self._dt,
                          float(observation[self._target]))
        self._first = False
        u = self._pid.output
        action = np.zeros(self._scale.shape[0])
        action[self._flexors] = max(u, 0.0)
        action[self._extensors] = max(-u, 0.0)
        return action * self._scale


class CrankPatternPolicy:
    """The scenario's crank-angle pattern as a cycling task's policy (no feedback on cadence).

    Each channel's intensity is the pattern's (config/cycling.yaml: the EMA team's
    windows, 43.7 mA) times its window's factor at the observed crank angle and
    cadence (ramps and the phase advance as :mod:`fes_sim.stimulation.crank_angle`),
    times ``scale``; a channel without a window gets 0. The task's held pulse
    width and frequency should be the pattern's (they are on ``fes_sim/Cycling-v0``).
    """

    def __init__(self, spaces: TaskSpaces, scale: float = 1.0) -> None:
        names = spaces.observation_names
        if 'crank.cos' not in names:
            raise ValueError('policy: CrankPatternPolicy needs a cycling task (crank.cos, '
                             f'crank.sin, cadence observed); observation: {list(names)}')
        if isinstance(scale, bool) or not isinstance(scale, (int, float)) or \
                not math.isfinite(scale) or scale < 0.0:
            raise ValueError(f'policy: scale must be a number >= 0, got {scale!r}')
        pattern = spaces.scenario.crank_pattern
        if not pattern.windows:
            raise ValueError(f'policy: scenario {spaces.scenario.name!r} has no crank-angle '
                             'pattern')
        windows = {w.channel: w for w in pattern.windows}
        self._windows = [(i, windows[c]) for i, c in enumerate(spaces.task.channels)
                         if c in windows]
        self._lead = pattern.lead_s
        self._scale = float(scale)
        self._n = len(spaces.task.channels)

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        from fes_sim.stimulation.crank_angle import window_factor
        theta = math.atan2(float(observation[1]), float(observation[0]))
        omega = float(observation[2]) * (2.0 * math.pi / 60.0)
        read = theta + self._lead * omega
        action = np.zeros(self._n)
        for i, w in self._windows:
            action[i] = self._scale * w.intensity * window_factor(read, w.start_rad,
                                                                  w.width_rad, w.ramp_rad)
        return action


def load_policy(spec: str, spaces: TaskSpaces,
                kwargs: 'Mapping[str, Any] | None' = None) -> Policy:
    """Build the policy ``Factory(spaces, **kwargs)`` of ``spec`` = 'package.module:Factory'.

    ValueError names a malformed spec, a module or attribute not found, or a
    factory that did not return a callable.
    """
    module_name, sep, attr = spec.partition(':')
    if not sep or not module_name or not attr:
        raise ValueError(f'policy: must be package.module:Factory, got {spec!r}')
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        raise ValueError(f'policy: cannot import {module_name!r}: {err}') from None
    factory = getattr(module, attr, None)
    if not callable(factory):
        raise ValueError(f'policy: {module_name} has no callable {attr!r}')
    policy = factory(spaces, **dict(kwargs or {}))
    if not callable(policy):
        raise ValueError(f'policy: {spec}(...) returned {type(policy).__name__}, '
                         'not a callable policy(observation) -> action')
    return policy


def reset_policy(policy: Policy) -> None:
    """Call the policy's ``reset()`` if it has one."""
    reset = getattr(policy, 'reset', None)
    if callable(reset):
        reset()


@dataclass(frozen=True)
class Evaluation:
    """Outcome of :func:`evaluate_policy`.

    One return per episode, their mean, and the rms tracking error (rad) over
    every control period of every episode.
    """

    returns: tuple[float, ...]
    mean_return: float
    rms_error_rad: float
    steps: int


def evaluate_policy(env_id: str, policy: 'str | Policy', seed: int = 0, episodes: int = 1,
                    policy_kwargs: 'Mapping[str, Any] | None' = None,
                    **env_kwargs: Any) -> Evaluation:
    """Run ``episodes`` episodes of ``env_id`` with ``policy``, episode i reset with seed + i.

    policy: a policy, or a 'package.module:Factory' spec built with ``policy_kwargs``
    (plain data, so a sweep can send it to a worker); env_kwargs go to
    ``gymnasium.make`` (``randomise=True``, ...). Deterministic: the same arguments
    give the same Evaluation.
    """
    import gymnasium

    from fes_sim_gymnasium import register_envs
    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f'episodes: must be a whole number >= 1, got {episodes!r}')
    register_envs()
    env = gymnasium.make(env_id, **env_kwargs)
    try:
        if env.unwrapped.cycling:
            raise ValueError(f'env_id: {env_id} is a cycling task (a cadence error, no joint '
                             'error): step it yourself (docs/gym.md)')
        spaces = env.unwrapped.spaces
        if isinstance(policy, str):
            policy = load_policy(policy, spaces, policy_kwargs)
        returns, squares, steps = [], 0.0, 0
        for episode in range(episodes):
            reset_policy(policy)
            obs, _ = env.reset(seed=seed + episode)
            total, done = 0.0, False
            while not done:
                obs, reward, terminated, truncated, info = env.step(policy(obs))
                total += float(reward)
                squares += info['error_rad'] ** 2
                steps += 1
                done = terminated or truncated
            returns.append(total)
    finally:
        env.close()
    return Evaluation(tuple(returns), float(np.mean(returns)), math.sqrt(squares / steps), steps)
