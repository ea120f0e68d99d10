"""fes_sim: human motion under Functional Electrical Stimulation, for ROS 2 Jazzy."""

__version__ = '0.1.0'


def __getattr__(name: str):
    """Import :mod:`fes_sim.identify` on first use: ``fes_sim.identify(...)`` fits a model."""
    if name == 'identify':
        import importlib
        return importlib.import_module('fes_sim.identify')
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
