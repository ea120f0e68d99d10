"""numba's cache directory follows the sources, and its files tell what it holds."""

import importlib.util
import os
import subprocess
import sys
import time

import numba
from numba.core import config

from fes_sim import numba_cache
from fes_sim.sim.engine import NODE_KERNELS


def write_package(root, files):
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding='utf-8')


def test_the_fingerprint_changes_with_any_source_file(tmp_path):
    write_package(tmp_path, {'a.py': 'X = 1\n', 'sub/b.py': 'Y = 2\n', 'notes.txt': 'n'})
    first = numba_cache.fingerprint(tmp_path)
    assert numba_cache.fingerprint(tmp_path) == first
    (tmp_path / 'notes.txt').write_text('not a source file', encoding='utf-8')
    assert numba_cache.fingerprint(tmp_path) == first
    # A constant in a file without any compiled function: numba's own check would miss it.
    (tmp_path / 'sub' / 'b.py').write_text('Y = 3\n', encoding='utf-8')
    second = numba_cache.fingerprint(tmp_path)
    assert second != first
    (tmp_path / 'c.py').write_text('', encoding='utf-8')
    assert numba_cache.fingerprint(tmp_path) not in (first, second)


def test_this_process_caches_under_the_directory_of_its_sources():
    target = numba_cache.cache_root() / numba_cache.fingerprint()
    assert os.environ['NUMBA_CACHE_DIR'] == str(target) == config.CACHE_DIR
    for kernel in NODE_KERNELS:
        assert str(kernel._cache._cache_path).startswith(str(target))


def test_a_cache_directory_the_user_sets_is_kept(monkeypatch, tmp_path):
    monkeypatch.setenv('NUMBA_CACHE_DIR', str(tmp_path / 'mine'))
    monkeypatch.delenv(numba_cache.ENV_MARK, raising=False)
    assert numba_cache.configure() is None
    assert os.environ['NUMBA_CACHE_DIR'] == str(tmp_path / 'mine')


def test_a_new_source_version_gets_its_own_directory_and_old_ones_go(monkeypatch, tmp_path):
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path))
    monkeypatch.delenv('NUMBA_CACHE_DIR')
    monkeypatch.setenv(numba_cache.ENV_MARK, '')
    monkeypatch.setattr(config, 'CACHE_DIR', config.CACHE_DIR)
    root = tmp_path / 'fes_sim' / 'numba'
    for k in range(numba_cache.KEPT + 2):
        old = root / f'old{k}'
        old.mkdir(parents=True)
        os.utime(old, (time.time() - 100 * (k + 1),) * 2)
    target = numba_cache.configure()
    assert target == root / numba_cache.fingerprint() and target.is_dir()
    assert os.environ['NUMBA_CACHE_DIR'] == str(target) == config.CACHE_DIR
    assert sorted(p.name for p in root.iterdir()) == sorted(
        [target.name] + [f'old{k}' for k in range(numba_cache.KEPT)])


KERNEL_SOURCE = """
from numba import njit


@njit(cache=True)
def twice(x):
    return 2.0 * x
"""


def load_module(path, name):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_compiled_function_is_told_cached_from_the_cache_files(monkeypatch, tmp_path):
    """Not cached before its first call; cached once compiled; not once its source changes."""
    cache = tmp_path / 'cache'
    # numba reads the setting per function, and reloads it from the environment
    # when it compiles.
    monkeypatch.setenv('NUMBA_CACHE_DIR', str(cache))
    monkeypatch.setattr(config, 'CACHE_DIR', str(cache))
    source = tmp_path / 'sources' / 'kernel_module.py'
    write_package(source.parent, {source.name: KERNEL_SOURCE})
    module = load_module(source, 'kernel_module_cached')
    assert not numba_cache.kernels_cached([module.twice])
    assert module.twice(1.5) == 3.0                          # compiles and saves it
    assert numba_cache.kernels_cached([module.twice])
    assert numba_cache.kernels_cached([module.twice], str(cache))
    assert not numba_cache.kernels_cached([module.twice], str(tmp_path / 'elsewhere'))
    # An index another numba version wrote: numba would compile again.
    (index,) = cache.rglob('*.nbi')
    written = index.read_bytes()
    index.write_bytes(written.replace(numba.__version__.encode(), b'0' * len(numba.__version__)))
    assert not numba_cache.kernels_cached([module.twice])
    index.write_bytes(written)
    assert numba_cache.kernels_cached([module.twice])
    # Written after the cache: numba would compile again, and so it is not cached.
    later = time.time() + 10.0
    os.utime(source, (later, later))
    assert not numba_cache.kernels_cached([module.twice])


def test_an_empty_cache_is_told_apart_so_that_the_compile_is_announced(tmp_path):
    """The nodes' kernels in a fresh process with an empty cache directory: not cached."""
    code = ('from fes_sim.body.kinematics import TF_KERNELS\n'
            'from fes_sim.numba_cache import kernels_cached\n'
            'from fes_sim.sim.engine import NODE_KERNELS\n'
            'print(kernels_cached(NODE_KERNELS + TF_KERNELS))\n')
    run = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         env={**os.environ, 'NUMBA_CACHE_DIR': str(tmp_path)}, check=True)
    assert run.stdout.strip() == 'False'
