"""Registration of the fes_sim environments with Gymnasium, without importing fes_sim.

Gymnasium 1.x no longer reads the ``gymnasium.envs`` entry points that 0.26-0.29
loaded at import (its plugin system was removed in 1.0): an id resolves only if
the module that registers it was imported, or is named in the id
(``gymnasium.make('fes_sim.gym:fes_sim/KneeTracking-v0')``). So that the bare id
works in a fresh process, the install puts ``fes_sim-gymnasium.pth`` into
site-packages; its one line calls :func:`install_import_hook` at interpreter
start, which only adds a finder to ``sys.meta_path``: when (and if) Gymnasium is
first imported, :func:`register_envs` runs right after it. The setup.py entry
point serves Gymnasium 0.26-0.29, which still call it.

A module of its own beside the ``fes_sim`` package, on the standard library
alone: every Python process of the environment imports it, and importing
``fes_sim`` would configure numba's cache (:mod:`fes_sim.numba_cache`).
Registration is cheap (string entry points): fes_sim, the environment module,
the engine and numba load when the first environment is made.
:mod:`fes_sim.gym` imports it too, so ``import fes_sim.gym`` registers the ids.
"""

# No typing import (annotations stay unevaluated): it would cost more than the rest.
from __future__ import annotations

import importlib.machinery
import importlib.util
import sys
from types import ModuleType

ENV_IDS = ('fes_sim/KneeTracking-v0', 'fes_sim/KneeHold-v0', 'fes_sim/Cycling-v0')
ENTRY_POINT = 'fes_sim.gym.env:FesEnv'


def register_envs() -> None:
    """Register every id of :data:`ENV_IDS` not yet registered (idempotent).

    No ``max_episode_steps``: the environment truncates at its task's duration
    itself, which ``gymnasium.make(id, duration_s=...)`` may change.
    """
    # From gymnasium.envs.registration: Gymnasium 0.26-0.29 call this from their own
    # package's import, before `gymnasium.register` exists.
    from gymnasium.envs.registration import register, registry
    for env_id in ENV_IDS:
        if env_id not in registry:
            register(id=env_id, entry_point=ENTRY_POINT, kwargs={'task': env_id})


# Plain classes, not importlib.abc's: this module loads at every interpreter start.
class _RegisterAfterImport:
    """Gymnasium's own loader, then :func:`register_envs`."""

    def __init__(self, loader: importlib.machinery.SourceFileLoader) -> None:
        self._loader = loader

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return self._loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self._loader.exec_module(module)
        try:
            register_envs()
        except Exception as err:     # never break `import gymnasium` for anyone
            print(f'fes_sim: the Gymnasium environments were not registered: {err}',
                  file=sys.stderr)


class GymnasiumImportHook:
    """Finds nothing itself; on the first import of Gymnasium, wraps its loader."""

    def find_spec(self, name: str, path: list[str] | None,
                  target: ModuleType | None = None) -> importlib.machinery.ModuleSpec | None:
        if name != 'gymnasium':
            return None
        sys.meta_path.remove(self)       # once; and so find_spec below finds the real one
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.loader is not None:
            spec.loader = _RegisterAfterImport(spec.loader)
        return spec


def install_import_hook() -> None:
    """Register the environments now if Gymnasium is imported, else when it is."""
    if 'gymnasium' in sys.modules:
        register_envs()
    elif not any(isinstance(f, GymnasiumImportHook) for f in sys.meta_path):
        sys.meta_path.insert(0, GymnasiumImportHook())
