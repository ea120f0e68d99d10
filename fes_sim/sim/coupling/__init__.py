"""How a scenario's muscles and body exchange eps, deps/dt and torques: one class per coupling.

:func:`couple` builds the scenario's body and geometry and picks the
coupling class once, as scipy's ``solve_ivp`` picks its solver class: the
muscle geometry decides the sides (constant moment arms:
:mod:`~fes_sim.sim.coupling.arms`; muscle paths:
:mod:`~fes_sim.sim.coupling.paths`), the body's dynamics whether the body
side and the fused loop are compiled (``Body.compiled_dynamics``,
:mod:`fes_sim.body.compiled_step`) or the body is stepped from Python.
Every class has the interface of
:class:`~fes_sim.sim.coupling.protocol.Coupling`; the engine, the nodes'
cores and the gym stepper call its methods and never ask which it is.
"""

from fes_sim.body.dynamics import Body
from fes_sim.body.paths.binding import BodyPaths
from fes_sim.scenario import Scenario
from fes_sim.sim.coupling.arms import ArmCoupling, PolynomialArmCoupling, SteppedArmCoupling
from fes_sim.sim.coupling.paths import PathCoupling, SteppedPathCoupling
from fes_sim.sim.coupling.protocol import Coupling


def couple(scenario: Scenario) -> Coupling:
    """Return the coupling of ``scenario``: its body, bound geometry and both sides.

    Built alike by the engine, the muscle node and the body node, so that all
    three compute eps, deps/dt and joint torques with the same arithmetic.
    """
    if scenario.cycling is not None:
        raise ValueError("a ride (a cycling block) runs in the engine's ride loop "
                         '(fes_sim.sim.cycling) and, in the nodes, on the ride cores '
                         '(fes_sim.sim.lockstep.ride), not on a coupling')
    body = Body(scenario.body)
    geometry = scenario.geometry.for_body(body)
    compiled = body.compiled_dynamics is not None
    if isinstance(geometry, BodyPaths):
        return (PathCoupling if compiled else SteppedPathCoupling)(scenario, body, geometry)
    if geometry.affine_terms() is None:
        return PolynomialArmCoupling(scenario, body, geometry)
    return (ArmCoupling if compiled else SteppedArmCoupling)(scenario, body, geometry)
