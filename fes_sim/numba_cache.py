"""Where numba keeps fes_sim's compiled functions: a directory per version of the sources.

numba's own cache (``cache=True``) recompiles a function when its own file
changes, not when a function it calls or inlines from another file does, nor
when a module constant it froze in changes: after such an edit, or an
upgrade that changes only those files, it would load the old machine code
and compute with it. So fes_sim gives numba a cache directory named by a
hash of the path, size and modification time of every ``.py`` file of the
package (:func:`fingerprint`): any change to the sources starts an empty
cache (as numba itself tells a file's change, from its size and time).

:func:`configure` runs when ``fes_sim`` is imported, before any compiled
function is defined. It sets ``NUMBA_CACHE_DIR`` for this process and the
processes it starts (nodes, Dask workers), unless the environment sets it
already (then the user's directory is used as it is), under
``$XDG_CACHE_HOME/fes_sim/numba/`` (default ``~/.cache``), and removes the
directories of other sources there beyond the :data:`KEPT` most recent.

:func:`kernels_cached` tells from the cache directory's files whether
compiled functions are there already (``fes-sim run`` says that the nodes
compile theirs when they are not: the start would look hung).
"""

import hashlib
import inspect
import os
from pathlib import Path
import shutil
import sys
from typing import Any, Iterable, Optional

PACKAGE = Path(__file__).resolve().parent
# Cache directories of other source versions kept besides the current one [chosen: a few
# branches or checkouts in use at a time; each holds some tens of MB].
KEPT = 3
# Set by configure() when fes_sim chose the directory (not the user).
ENV_MARK = 'FES_SIM_NUMBA_CACHE_FROM'


def fingerprint(package: Path = PACKAGE) -> str:
    """Return a hash (16 hex digits) of the path, size and mtime of ``package``'s .py files."""
    digest = hashlib.sha256()
    for path in sorted(package.rglob('*.py')):
        stat = path.stat()
        digest.update(f'{path.relative_to(package)}\0{stat.st_size}\0{stat.st_mtime_ns}\0'
                      .encode())
    return digest.hexdigest()[:16]


def cache_root() -> Path:
    """Return the directory that holds one cache directory per source version."""
    base = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    return Path(base) / 'fes_sim' / 'numba'


def _prune(root: Path, keep: Path) -> None:
    """Remove the cache directories under ``root`` beyond the KEPT most recent (and ``keep``)."""
    try:
        others = sorted((p for p in root.iterdir() if p.is_dir() and p != keep),
                        key=lambda p: p.stat().st_mtime, reverse=True)
    except OSError:
        return
    for old in others[KEPT:]:
        shutil.rmtree(old, ignore_errors=True)


def configure() -> Optional[Path]:
    """Point numba at this source version's cache directory; return it (None: the user's).

    Called by ``fes_sim/__init__.py``. Also sets numba's own setting when
    numba is imported already (its cache directories are fixed when a
    compiled function is defined, which fes_sim's modules do after this).
    """
    chosen = os.environ.get('NUMBA_CACHE_DIR')
    if chosen and os.environ.get(ENV_MARK) != chosen:
        return None                          # the user's own directory
    try:
        root = cache_root()
        target = root / fingerprint()
        fresh = not target.exists()
        target.mkdir(parents=True, exist_ok=True)
        if fresh:
            _prune(root, target)
    except OSError:
        return None                          # no writable cache home: numba's default
    os.environ['NUMBA_CACHE_DIR'] = str(target)
    os.environ[ENV_MARK] = str(target)
    if 'numba' in sys.modules:
        from numba.core import config
        config.CACHE_DIR = str(target)
    return target


def _index_name(py_func: Any) -> str:
    """Return the name of numba's index file of a function cached by numba.

    ``<module file stem>.<qualname>-<first line>.py<major><minor><abiflags>.nbi``;
    its compiled versions are ``<same stem>.<n>.nbc`` beside it.
    """
    stem = Path(inspect.getfile(py_func)).stem
    qualname = py_func.__qualname__.replace('<', '').replace('>', '')
    return (f'{stem}.{qualname}-{py_func.__code__.co_firstlineno}.py{sys.version_info[0]}'
            f'{sys.version_info[1]}{getattr(sys, "abiflags", "")}.nbi')


def kernel_cached(kernel: Any, cache_dir: Optional[str] = None) -> bool:
    """Whether numba's cache holds compiled code of ``kernel`` (a ``cache=True`` function).

    That is an index file of this numba version for the function, written
    after its source file last changed, with a compiled version beside it.
    cache_dir: numba's cache directory (default: the one it uses,
    ``NUMBA_CACHE_DIR``); without one, the ``__pycache__`` beside the source.
    A function whose index is found nowhere is not cached: it compiles when
    first called.
    """
    import numba
    from numba.core import config
    py_func = kernel.py_func
    source = Path(inspect.getfile(py_func))
    name = _index_name(py_func)
    root = cache_dir if cache_dir is not None else config.CACHE_DIR
    # numba keeps a source directory's functions in <directory name>_<hash of its path>.
    candidates = (Path(root).glob(f'{source.parent.name}_*/{name}') if root
                  else [source.parent / '__pycache__' / name])
    version = numba.__version__.encode()
    for index in candidates:
        try:
            if index.stat().st_mtime < source.stat().st_mtime:
                continue
            with index.open('rb') as f:
                header = f.read(64)           # starts with the numba version, pickled
        except OSError:
            continue
        data = index.name[:-len('.nbi')]
        if version in header and any(index.parent.glob(f'{data}.*.nbc')):
            return True
    return False


def kernels_cached(kernels: Iterable[Any], cache_dir: Optional[str] = None) -> bool:
    """Whether numba's cache holds every one of ``kernels`` (:func:`kernel_cached`)."""
    return all(kernel_cached(kernel, cache_dir) for kernel in kernels)
