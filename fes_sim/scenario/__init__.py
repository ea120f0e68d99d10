"""Scenarios: a YAML file read and validated into a :class:`Scenario`, and its external block.

- :mod:`~fes_sim.scenario.loading`: :func:`load`, :func:`load_text`, :func:`from_mapping`;
- :mod:`~fes_sim.scenario.external`: who sends the stimulation (``external:``);
- :mod:`~fes_sim.scenario.path_muscles`: the DEMAR constants of a path geometry's muscles.

Pure: nothing here imports rclpy.
"""

from fes_sim.scenario.loading import (DEFAULT_STEP_S, from_mapping, load, load_text, MAX_STEP_S,
                                      parse_yaml, read_yaml, REQUIRED_KEYS, Scenario, TOP_KEYS)

__all__ = [
    'DEFAULT_STEP_S', 'MAX_STEP_S', 'REQUIRED_KEYS', 'Scenario', 'TOP_KEYS', 'from_mapping',
    'load', 'load_text', 'parse_yaml', 'read_yaml',
]
