"""fes_sim: human motion under Functional Electrical Stimulation, for ROS 2 Jazzy."""

from fes_sim import numba_cache as _numba_cache

__version__ = '0.1.0'

# Before any compiled function is defined: numba's cache directory for these sources.
_numba_cache.configure()


def __getattr__(name: str):
    """Import :mod:`fes_sim.identify` on first use: ``fes_sim.identify(...)`` fits a model."""
    if name == 'identify':
        import importlib
        return importlib.import_module('fes_sim.identify')
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
