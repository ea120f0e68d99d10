"""Where the shipped files are, and how output files are written (checked, atomically)."""

import os
from pathlib import Path
import tempfile
from typing import Callable


def config_dir() -> Path:
    """Return the shipped config/ directory (scenarios, muscle paths, DDS profile).

    A source checkout (or editable install) has it beside the package; an
    installed package has it under share/fes_sim/config of its ament prefix.
    """
    source = Path(__file__).resolve().parent.parent / 'config'
    if source.is_dir():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory('fes_sim')) / 'config'
    except (ImportError, LookupError, ValueError):
        return source


def check_writable(path: 'str | Path', option: str, directory: bool = False) -> Path:
    """Refuse an output that cannot be written, before anything runs; return it.

    path: the file as the user gave it, whose directory must exist and take a
    new file, which is tried; with ``directory``, a directory to write in (made
    if missing, so its nearest existing ancestor must take it). ValueError
    names ``option`` and ``path``.
    """
    path = Path(path)
    target = path if directory else path.parent
    # A directory to be made (with its parents): the nearest one that exists takes it.
    while directory and not target.exists() and target != target.parent:
        target = target.parent
    where = str(target) or '.'
    if not target.is_dir():
        problem = 'does not exist' if not target.exists() else 'is not a directory'
        raise ValueError(f'{option} {path}: directory {where} {problem}')
    if not directory and path.is_dir():
        raise ValueError(f'{option} {path}: is a directory; give a file name')
    try:
        handle, probe = tempfile.mkstemp(dir=target, prefix='.fes-sim-probe-')
    except OSError as err:
        raise ValueError(f'{option} {path}: cannot write in {where}: '
                         f'{err.strerror or err}') from None
    os.close(handle)
    os.unlink(probe)
    return path


def _temporary(target: Path) -> Path:
    """Return a temporary name beside ``target``, same suffix (matplotlib picks the format)."""
    return target.with_name(f'.{target.stem}.tmp{os.getpid()}{target.suffix}')


def write_atomically(target: Path, write: Callable[[Path], object]) -> object:
    """Return ``write(tmp)`` after renaming the file it wrote, beside ``target``, to ``target``.

    OSError names ``target`` if the directory is missing or the writing fails;
    no temporary file is left behind.
    """
    if not target.parent.is_dir():
        raise OSError(f'{target.parent}: no such directory')
    tmp = _temporary(target)
    try:
        try:
            result = write(tmp)
            os.replace(tmp, target)
        except OSError as err:
            # Name the file asked for, not the temporary one.
            raise OSError(f'cannot write {target}: {err.strerror or err}') from None
        return result
    finally:
        if tmp.exists():
            tmp.unlink()
