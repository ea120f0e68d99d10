"""The nodes of a co-simulated run as plain data: who runs, from which module, with what.

A recording keeps them as its provenance (:mod:`fes_sim.recording.provenance`)
and ``fes-sim run --from`` starts them again; the launcher plans a run with
them (:mod:`fes_sim.ros.run_plan`). They live with the recording so that
reading a recording needs neither the ROS layer nor the simulation.
"""

from dataclasses import dataclass, field
from typing import Any, Sequence


@dataclass(frozen=True)
class NodeSpec:
    """One node of a run: its name, Python module (``python -m``) and parameters.

    The module also names the node's class (``NODE_CLASS``), which a run in
    one process builds (:mod:`fes_sim.ros.single_process`).
    """

    name: str
    module: str
    executable: str
    parameters: dict[str, Any] = field(default_factory=dict)


def parameter_document(scenario_spec: str, specs: Sequence[NodeSpec]) -> dict[str, Any]:
    """Build the ROS parameter file content for ``specs``; ``scenario_spec`` is shared by all."""
    document: dict[str, Any] = {'/**': {'ros__parameters': {'scenario': scenario_spec}}}
    for spec in specs:
        # Empty lists are left out: rcl cannot type them; every list has a default.
        parameters = {k: v for k, v in spec.parameters.items()
                      if not (isinstance(v, list) and not v)}
        if parameters:
            document[f'/**/{spec.name}'] = {'ros__parameters': parameters}
    return document
