"""Gymnasium environments for learning FES controllers (docs/gym.md).

``gymnasium.make('fes_sim/KneeTracking-v0')``, ``'fes_sim/KneeHold-v0'`` and
``'fes_sim/Cycling-v0'``:
the module ``fes_sim_gymnasium`` (beside this package) registers them when
Gymnasium is imported (after ``pip install``; no ``import fes_sim`` needed).
Importing this package stays cheap: it registers the ids; the environment,
the engine and numba load with the first environment made.

- :mod:`~fes_sim.gym.tasks`: the tasks (scenario, action, target, reward);
- :mod:`~fes_sim.gym.spaces`: observation and action layout, shared with the ROS node;
- :mod:`~fes_sim.gym.stepping`: the scenario advanced one control period per call;
- :mod:`~fes_sim.gym.env`: the environment; :mod:`~fes_sim.gym.subject`: subjects
  drawn per episode;
- :mod:`~fes_sim.gym.policy`: policies (the PID baseline), loading one by name,
  :func:`~fes_sim.gym.policy.evaluate_policy`.
"""

from typing import Any

from fes_sim_gymnasium import ENV_IDS, register_envs

__all__ = ['ENV_IDS', 'evaluate_policy', 'register_envs']


def evaluate_policy(*args: Any, **kwargs: Any) -> Any:
    """:func:`fes_sim.gym.policy.evaluate_policy` (imported on first use)."""
    from fes_sim.gym.policy import evaluate_policy as evaluate
    return evaluate(*args, **kwargs)
