"""The learning tasks: which scenario, what the agent sets, what it tracks, how it is scored.

A task is a :class:`TaskConfig`; :data:`TASKS` names the registered ones by their
Gymnasium id. Every field can be overridden by a keyword of ``gymnasium.make``
(``gymnasium.make('fes_sim/KneeTracking-v0', observe_muscles=True)``) or of
:func:`task_config`. Nothing here imports Gymnasium: the ROS controller node
builds its observations from the same :class:`TaskConfig`.

Reward of one control period j (docs/gym.md)::

    r_j = -[ (e_j / error_scale_rad)^2 + stimulation_cost * sum_i (a_ij / a_max_i)^2 ]

e_j = q_j - q*_j (rad): the controlled joint's angle minus the target at the end
of the period; a_ij the action of channel i over the period, a_max_i its upper
bound (the guard's limit of that channel).

A cycling task (its scenario has a ``cycling`` block, its target a
:class:`CadenceTarget`, its joint ``crank``) scores the cadence instead::

    r_j = -[ (e_j / cadence_error_scale_rpm)^2 + stimulation_cost * sum_i (a_ij / a_max_i)^2 ]

e_j = c_j - c* (rpm): the crank's cadence at the end of the period minus the
episode's target cadence, drawn at reset.
"""

from dataclasses import dataclass, fields, replace
import math
from typing import Any, Mapping

from fes_sim.files import config_dir

ACTIONS = ('pulse_width', 'intensity')


@dataclass(frozen=True)
class Target:
    """Target angle of the controlled joint: mean + amplitude cos(2 pi t / period) (rad).

    amplitude_rad 0: a constant target (period_s then unused).
    """

    mean_rad: float
    amplitude_rad: float = 0.0
    period_s: float = 1.0

    def at(self, t_s: float) -> float:
        """Target angle (rad) at simulated time t_s (s)."""
        if self.amplitude_rad == 0.0:
            return self.mean_rad
        return self.mean_rad + self.amplitude_rad * math.cos(2.0 * math.pi * t_s / self.period_s)


@dataclass(frozen=True)
class CadenceTarget:
    """Target cadence of a cycling task (rpm), drawn per episode uniformly in [low, high].

    ``reset(options={'target_cadence_rpm': c})`` sets it instead.
    """

    low_rpm: float
    high_rpm: float

    def check(self) -> None:
        """Raise ValueError naming the field unless 0 < low_rpm <= high_rpm, finite."""
        for name in ('low_rpm', 'high_rpm'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not math.isfinite(value) or value <= 0.0:
                raise ValueError(f'task.target.{name}: must be a positive number (rpm), '
                                 f'got {value!r}')
        if self.low_rpm > self.high_rpm:
            raise ValueError(f'task.target.low_rpm: {self.low_rpm!r} rpm is above high_rpm '
                             f'{self.high_rpm!r}')


@dataclass(frozen=True)
class SubjectRanges:
    """Per-episode subject randomisation: each muscle's factor drawn uniformly from a range.

    force_scale scales f_m, the maximal isometric force (DEMAR; ``a_rest`` or
    the family's force scale otherwise: see :func:`fes_sim.gym.subject.randomised_params`);
    fatigue_scale scales the fatigue rate (DEMAR alpha_phi).
    """

    # 1, [our choice: +-30 % of the calibrated force, the spread of FES-evoked
    # quadriceps torques between subjects being of this order or larger]
    force_scale: tuple[float, float] = (0.7, 1.3)
    # 1, [our choice: up to 1.5 times the calibrated fatigue rate, which was fitted to
    # Bickel 2004's able-bodied 44-45 % decline; their chronic SCI group declined 67 %]
    fatigue_scale: tuple[float, float] = (1.0, 1.5)


@dataclass(frozen=True)
class TaskConfig:
    """One task (module docstring). Times in s, angles in rad, pulse width s, intensity A."""

    scenario: str                      # scenario file, beside nothing: in config/ or a path
    joint: str                         # the controlled (tracked) joint, one of the free ones
    channels: tuple[str, ...]          # the stimulated muscles, in action order
    target: 'Target | CadenceTarget'
    duration_s: float                  # s, episode length (truncated after it)
    action: str = 'pulse_width'        # what the agent sets per channel: ACTIONS
    pulse_width_s: float = 450e-6      # s, held when action is 'intensity' [the PID's pw_max]
    intensity_a: float = 0.08          # A, held when action is 'pulse_width' [the PID's]
    frequency_hz: float = 40.0         # Hz, of a channel that is on [the PID's]
    control_period_s: float = 0.02     # s, one agent step [chosen: 50 Hz, a stimulator's
    #                                    update rate; surface FES 20-50 Hz pulse rates]
    error_scale_rad: float = 0.1       # rad, e at which the error term is 1 [our choice]
    stimulation_cost: float = 0.1      # 1, weight of the stimulation term [our choice]
    cadence_error_scale_rpm: float = 5.0  # rpm, cadence error at which the error term is 1
    #                                    (cycling tasks) [our choice]
    observe_muscles: bool = False      # add each muscle's force (N) and fatigue (1)
    randomise: bool = False            # draw the subject per episode (SubjectRanges)
    subject: SubjectRanges = SubjectRanges()

    def scenario_path(self) -> str:
        """Return the scenario file: in config/ if it is there, else as given."""
        path = config_dir() / self.scenario
        return self.scenario if not path.is_file() else str(path)


KNEE_TRACKING = TaskConfig(
    scenario='gym_knee_tracking.yaml', joint='right_knee',
    channels=('right_vasti', 'right_rectus_femoris', 'right_hamstrings'),
    # From hanging (pi/2) up to 0.7 rad and back every 4 s [our choice: a knee
    # extension exercise within the seated range the quadriceps reach].
    target=Target(mean_rad=1.1, amplitude_rad=0.4, period_s=4.0), duration_s=8.0)

KNEE_HOLD = TaskConfig(
    scenario='gym_knee_hold.yaml', joint='right_knee',
    channels=('right_vasti', 'right_rectus_femoris', 'right_hamstrings'),
    # Hold the shank 40 deg below horizontal for two minutes while the quadriceps
    # fatigue [our choice]; the agent sets the intensity, the pulse width held.
    target=Target(mean_rad=0.7), duration_s=120.0, action='intensity',
    stimulation_cost=0.3)

CYCLING = TaskConfig(
    # The trike of config/cycling.yaml (its own crank-angle pattern not applied): the
    # agent sets the intensity of the 8 channels every 20 ms; the crank starts at 50 rpm.
    scenario='cycling.yaml', joint='crank',
    channels=('right_vasti', 'right_rectus_femoris', 'right_hamstrings',
              'right_gluteus_maximus', 'left_vasti', 'left_rectus_femoris',
              'left_hamstrings', 'left_gluteus_maximus'),
    # 40-60 rpm [our choice: about the EMA team's riders' 50 rpm (docs/cycling.md),
    # within the 35-60 rpm of a steady FES ride]; 20 s, a dozen or more turns.
    target=CadenceTarget(low_rpm=40.0, high_rpm=60.0), duration_s=20.0, action='intensity',
    # 500 us, 30 Hz: config/cycling.yaml's pattern (the EMA team's pulse width).
    pulse_width_s=5e-4, frequency_hz=30.0)

TASKS: dict[str, TaskConfig] = {
    'fes_sim/KneeTracking-v0': KNEE_TRACKING,
    'fes_sim/KneeHold-v0': KNEE_HOLD,
    'fes_sim/Cycling-v0': CYCLING,
}


def task_config(task: 'str | TaskConfig', overrides: 'Mapping[str, Any] | None' = None
                ) -> TaskConfig:
    """Return the task named ``task`` (an id of :data:`TASKS`) or given, with ``overrides``.

    ValueError names an unknown task or field, or a field of the wrong kind.
    """
    if isinstance(task, str):
        if task not in TASKS:
            raise ValueError(f'task: unknown task {task!r}; known: {sorted(TASKS)}')
        task = TASKS[task]
    if not overrides:
        return task
    known = {f.name: f for f in fields(TaskConfig)}
    values = {}
    for key, value in overrides.items():
        if key not in known:
            raise ValueError(f'task: unknown field {key!r}; fields: {sorted(known)}')
        if key == 'channels':
            value = tuple(value)
        elif key == 'target' and isinstance(value, Mapping):
            kind = CadenceTarget if isinstance(task.target, CadenceTarget) else Target
            try:
                value = kind(**value)
            except TypeError as err:
                raise ValueError(f'task.target: {err}') from None
        elif key == 'subject' and isinstance(value, Mapping):
            value = SubjectRanges(**{k: tuple(v) for k, v in value.items()})
        values[key] = value
    return replace(task, **values)
