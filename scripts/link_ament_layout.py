"""Lay out the editable fes_sim in its prefix the way ament_python packages are.

An editable install puts fes_sim on sys.path and its console scripts in
bin/, but installs neither setup.py's data_files (the ament index marker,
share/fes_sim/package.xml, share/fes_sim/config/*) nor the executables in
lib/fes_sim/ where `ros2 run` looks. This script symlinks every data file
into the prefix, so edits to package.xml and config/ apply at once (as with
colcon's --symlink-install), and links lib/fes_sim/NAME to bin/NAME for every
console script. share/fes_sim/ and lib/fes_sim/ are laid anew each run.

Run it with the prefix's own interpreter: .venv/bin/python scripts/link_ament_layout.py
"""
import importlib.metadata
import os
import pathlib
import runpy
import shutil
import sys

import setuptools

REPO = pathlib.Path(__file__).resolve().parents[1]


def read_setup_arguments(setup_py: pathlib.Path) -> dict:
    """Return the keyword arguments setup.py passes to setuptools.setup()."""
    captured: dict = {}
    original_setup = setuptools.setup
    original_cwd = os.getcwd()
    setuptools.setup = lambda **kwargs: captured.update(kwargs)
    try:
        # setup.py globs paths relative to its own directory.
        os.chdir(setup_py.parent)
        runpy.run_path(str(setup_py), run_name='__main__')
    finally:
        setuptools.setup = original_setup
        os.chdir(original_cwd)
    return captured


def link(source: pathlib.Path, target: pathlib.Path) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    if target.is_symlink() or target.exists():
        target.unlink()
    target.symlink_to(source)


def main() -> int:
    prefix = pathlib.Path(sys.prefix)
    arguments = read_setup_arguments(REPO / 'setup.py')
    package = arguments['name']
    for owned in (prefix / 'share' / package, prefix / 'lib' / package):
        shutil.rmtree(owned, ignore_errors=True)

    data_files = 0
    for destination, files in arguments.get('data_files', []):
        for name in files:
            source = REPO / name
            link(source, prefix / destination / source.name)
            data_files += 1

    lib_dir = prefix / 'lib' / package
    lib_dir.mkdir(parents=True)
    scripts = sorted(
        entry_point.name
        for entry_point in importlib.metadata.distribution(package).entry_points
        if entry_point.group == 'console_scripts')
    for script in scripts:
        executable = prefix / 'bin' / script
        if not executable.is_file():
            print(f'link_ament_layout: {executable} is missing; is {package} installed?',
                  file=sys.stderr)
            return 1
        link(pathlib.Path(os.path.relpath(executable, lib_dir)), lib_dir / script)

    print(f'link_ament_layout: {package}: {data_files} data file(s) linked into {prefix}, '
          f'executables in {lib_dir}: {", ".join(scripts) or "none"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
