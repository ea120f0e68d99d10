"""Identification: fit a muscle model's parameters to a measured or recorded signal.

Pure numerics (no rclpy). :func:`identify` fits parameters of one muscle of a
scenario to a force, joint torque or joint angle trace and returns a
:class:`FitResult` (the FIT.json fields: values, standard errors,
correlations, rmse, r2, convergence, identifiability in words);
:func:`fes_sim.identify.data.from_recording` and
:func:`fes_sim.identify.data.from_csv` read the measurement. docs/identification.md
describes the method, the protocol of config/identification.yaml and the
synthetic recovery.

The package is itself callable: ``fes_sim.identify(scenario, muscle, t, y, fit)``
is ``fes_sim.identify.identify(...)``.
"""

import sys
import types
from typing import Any

from fes_sim.identify.fit import check_request, FitResult, identify
from fes_sim.identify.simulate import parse_signal, Signal

__all__ = ['FitResult', 'Signal', 'check_request', 'identify', 'parse_signal']


class _CallablePackage(types.ModuleType):
    """This package, callable as :func:`identify` (the name it is known by)."""

    def __call__(self, *args: Any, **kwargs: Any) -> FitResult:
        return identify(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage
