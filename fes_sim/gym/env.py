"""The Gymnasium environment: an agent sets the stimulation every control period.

:class:`FesEnv` runs a task (:mod:`fes_sim.gym.tasks`) on the in-process
engine's step functions (:class:`fes_sim.gym.stepping.ControlStepper`): each
``step(action)`` holds the action's stimulation setting (:mod:`fes_sim.gym.spaces`)
for one control period, advances the scenario by it, and returns the
observation at its end, the reward of the period, ``terminated`` False (no
state ends a task) and ``truncated`` True once the task's duration is reached.
``reset(seed=s)`` restarts at t = 0 from the scenario's posture, muscles rested;
with ``randomise`` it draws a new subject (:mod:`fes_sim.gym.subject`) from the
seeded generator. The same seed and actions give identical observations.

info of a step: ``time_s`` (s), ``error_rad`` (the controlled joint's angle minus
the target, rad).

A cycling task (a scenario with a ``cycling`` block: ``fes_sim/Cycling-v0``)
runs on the ride's compiled loop (:class:`fes_sim.gym.stepping.CrankStepper`)
with the layout of :class:`fes_sim.gym.spaces.CyclingSpaces`: ``reset`` draws
the episode's target cadence from the seeded generator (before any subject),
or takes ``options={'target_cadence_rpm': c}``; info has ``time_s``,
``error_rpm`` (cadence minus target, rpm) and ``target_cadence_rpm``.
"""

from typing import Any, Optional

import gymnasium
from gymnasium import spaces
import numpy as np

from fes_sim.gym.spaces import CyclingSpaces, TaskSpaces
from fes_sim.gym.stepping import ControlStepper, CrankStepper
from fes_sim.gym.subject import check_ranges, randomised_params
from fes_sim.gym.tasks import task_config, TaskConfig
from fes_sim.muscle import kernel
from fes_sim.scenario import load


class FesEnv(gymnasium.Env):
    """A fes_sim task as a Gymnasium environment (module docstring).

    task: an id of :data:`fes_sim.gym.tasks.TASKS` or a :class:`TaskConfig`;
    keywords override its fields (``observe_muscles=True``, ``randomise=True``, ...).
    """

    metadata: dict[str, Any] = {'render_modes': []}

    def __init__(self, task: 'str | TaskConfig' = 'fes_sim/KneeTracking-v0',
                 render_mode: Optional[str] = None, **overrides: Any) -> None:
        if render_mode is not None:
            raise ValueError(f'render_mode: this environment does not render, got {render_mode!r}')
        self.task = task_config(task, overrides)
        check_ranges(self.task.subject)
        scenario = load(self.task.scenario_path())
        self.cycling = scenario.cycling is not None
        if self.cycling:
            self._stepper: 'ControlStepper | CrankStepper' = CrankStepper(scenario)
            self.spaces: TaskSpaces = CyclingSpaces(self.task, scenario)
        else:
            self._stepper = ControlStepper(scenario)
            self.spaces = TaskSpaces(self.task, scenario, self._stepper.body.free_joint_names)
            self._base_q = self._stepper.body.nq - self._stepper.body.n_free
            self._base_v = self._stepper.body.nv - self._stepper.body.n_free
            self._joint = self._base_q + self.spaces.joint_index
        self._params = list(self._stepper.muscles.params)
        layout = self.spaces
        self.action_space = spaces.Box(layout.action_low, layout.action_high, dtype=np.float64)
        self.observation_space = spaces.Box(layout.observation_low, layout.observation_high,
                                            dtype=np.float64)
        self._period = 0

    def _observe(self) -> np.ndarray:
        stepper = self._stepper
        out = stepper.muscles.out
        if self.cycling:
            return self.spaces.crank_observation(stepper.theta, stepper.omega,
                                                 out[:, kernel.OUT_FORCE],
                                                 out[:, kernel.OUT_FATIGUE])
        return self.spaces.observation(stepper.q[self._base_q:], stepper.v[self._base_v:],
                                       stepper.time_s, out[:, kernel.OUT_FORCE],
                                       out[:, kernel.OUT_FATIGUE])

    def _score(self, clipped: np.ndarray) -> tuple[float, dict]:
        """Reward and info of the period just run."""
        stepper, t = self._stepper, self._stepper.time_s
        if self.cycling:
            reward, error = self.spaces.cadence_reward(stepper.omega, clipped)
            return reward, {'time_s': t, 'error_rpm': error,
                            'target_cadence_rpm': self.spaces.target_cadence_rpm}
        reward, error = self.spaces.reward(float(stepper.q[self._joint]), t, clipped)
        return reward, {'time_s': t, 'error_rad': error}

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None
              ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if self.cycling:
            options = dict(options or {})
            self.spaces.draw_target(self.np_random, options.pop('target_cadence_rpm', None))
            if options:
                raise ValueError(f'options: unknown key {sorted(options)[0]!r}; known: '
                                 "['target_cadence_rpm']")
        params = randomised_params(self._params, self.task.subject, self.np_random) \
            if self.task.randomise else None
        self._stepper.reset(params)
        self._period = 0
        _, info = self._score(self.spaces.action_low)
        return self._observe(), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        layout, stepper = self.spaces, self._stepper
        clipped = layout.clip(action)
        muscles = stepper.muscles
        layout.apply(clipped, muscles.pulse_width, muscles.intensity, muscles.frequency)
        stepper.advance(layout.period_steps)
        self._period += 1
        reward, info = self._score(clipped)
        truncated = self._period >= layout.episode_periods
        return self._observe(), reward, False, truncated, info

    @property
    def subject(self) -> list:
        """The current muscles' parameters (scenario order): the drawn subject."""
        return list(self._stepper.muscles.params)
