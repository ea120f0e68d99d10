"""A body dynamics' compiled step, an argument of compiled loops that numba's cache keeps.

Every compiled body dynamics (the independent hinges of
:mod:`fes_sim.body.dynamics`, or any other) provides one numba function of
the shape::

    step(q, v, tau_free, params, dt, substeps, rk4) -> (q_new, v_new, err)

q (nq,) and v (nv,) the Body's state (rad, rad/s; a floating base first),
tau_free (n_free,) N m the muscle torques on the free joints, params its
fixed parameters (any type numba compiles: an array, a tuple of arrays, a
named tuple), dt (s) split into ``substeps`` equal steps, rk4 (False:
semi-implicit Euler). It returns new arrays and an error code: 0 ok, 1 q,
2 v, 3 tau_free not finite, 4 result not finite
(:func:`fes_sim.body.dynamics.step_error_name`). A :class:`BodyStep` names
the function, and :class:`CompiledDynamics` holds it with its fixed
arguments: ``Body.compiled_dynamics``, chosen once when the Body is built.

Compiled loops (the engine's fused loops and its exchange sides) take the
step as an argument, a :class:`BodyStep`, and call
``advance_body(step, q, v, tau_free, params, dt, substeps, rk4)``.
Why not the numba dispatcher itself (a first-class function argument): numba
types a dispatcher argument by the dispatcher object, and its cache index
holds that object pickled with an identifier drawn anew in every process, so
a loop taking one never finds its cache entry again; it compiles in every
process and its cache file grows by one entry each time. A
:class:`BodyStep`'s numba type is :class:`BodyStepType`, keyed by the step's
name alone, so a loop's cache entry holds across processes; ``advance_body``
is an ``overload`` that, when the loop compiles, calls the function
registered under that name: a direct call (LLVM may inline it), no branch
on the kind at run time. numba's cache does not see a change of the step's
source from the loop's file, but fes_sim's cache directory follows every
source file (:mod:`fes_sim.numba_cache`).
"""

from dataclasses import dataclass
from typing import Any, Callable

from numba import types
from numba.extending import models, NativeValue, overload, register_model, unbox
import numpy as np

# The compiled step function of each BodyStep, by name (what advance_body calls).
_FUNCTIONS: dict[str, Callable[..., tuple]] = {}


class BodyStepType(types.Type):
    """numba type of a :class:`BodyStep`: one per step name (its cache key)."""

    def __init__(self, name: str) -> None:
        self.step_name = name
        super().__init__(name=f'BodyStep({name})')


register_model(BodyStepType)(models.OpaqueModel)


@unbox(BodyStepType)
def _unbox_body_step(typ: BodyStepType, obj: Any, c: Any) -> NativeValue:
    # Nothing to carry at run time: the type alone selects the function.
    return NativeValue(c.context.get_dummy_value())


def _same_function(a: Any, b: Any) -> bool:
    """Whether a and b are one function (also after its module was imported again)."""
    fa, fb = getattr(a, 'py_func', a), getattr(b, 'py_func', b)
    return (fa.__module__, fa.__qualname__) == (fb.__module__, fb.__qualname__)


class BodyStep:
    """A compiled body step function under a name, to pass to compiled loops.

    ``name``: unique per function (it names the compiled loops' cache
    entries); ``function``: the numba function of the module docstring's
    shape. Called from Python, it calls the function.
    """

    def __init__(self, name: str, function: Callable[..., tuple]) -> None:
        known = _FUNCTIONS.get(name)
        if known is not None and not _same_function(known, function):
            raise ValueError(f'body step {name!r}: the name is taken by {known!r}')
        _FUNCTIONS[name] = function
        self.name = name
        self.function = function
        # numba's typeof reads this attribute (in its compiled argument check).
        self._numba_type_ = BodyStepType(name)

    def __call__(self, q: np.ndarray, v: np.ndarray, tau_free: np.ndarray, params: Any,
                 dt: float, substeps: int, rk4: bool) -> tuple:
        """Run the step (Python caller): (q_new, v_new, error code)."""
        return self.function(q, v, tau_free, params, dt, substeps, rk4)

    def __repr__(self) -> str:
        return f'BodyStep({self.name!r})'


def advance_body(step: BodyStep, q: np.ndarray, v: np.ndarray, tau_free: np.ndarray,
                 params: Any, dt: float, substeps: int, rk4: bool) -> tuple:
    """Run ``step``'s function: (q_new, v_new, error code). Compiled code calls it directly."""
    return step.function(q, v, tau_free, params, dt, substeps, rk4)


@overload(advance_body)
def _advance_body_compiled(step, q, v, tau_free, params, dt, substeps, rk4):
    # No annotations: numba compares this signature with impl's, names and all.
    if not isinstance(step, BodyStepType):
        return None
    function = _FUNCTIONS[step.step_name]

    def impl(step, q, v, tau_free, params, dt, substeps, rk4):
        return function(q, v, tau_free, params, dt, substeps, rk4)
    return impl


@dataclass(frozen=True)
class CompiledDynamics:
    """A Body's compiled dynamics: its step and the step's fixed arguments.

    params: the step's parameters; dt_s (s), substeps, rk4 as in the module
    docstring.
    """

    step: BodyStep
    params: Any
    dt_s: float
    substeps: int
    rk4: bool
