"""fes_sim, fes_sim_msgs and tf2_msgs are installed where the ament index and `ros2 run` look."""
import importlib.metadata
import os
import pathlib
import sys

from ament_index_python.packages import get_package_prefix, get_package_share_directory

import fes_sim

REPO_ROOT = pathlib.Path(__file__).resolve().parents[2]
PREFIX = pathlib.Path(sys.prefix)


def test_fes_sim_is_the_editable_working_tree():
    assert pathlib.Path(fes_sim.__file__).resolve().parent == REPO_ROOT / 'fes_sim'


def test_packages_are_in_the_venv_prefix():
    for package in ('fes_sim', 'fes_sim_msgs', 'tf2_msgs'):
        assert pathlib.Path(get_package_prefix(package)).resolve() == PREFIX.resolve(), package


def test_fes_sim_share_holds_package_xml_and_config():
    share = pathlib.Path(get_package_share_directory('fes_sim'))
    assert (share / 'package.xml').read_text() == (REPO_ROOT / 'package.xml').read_text()
    sources = [p for p in (REPO_ROOT / 'config').rglob('*') if p.is_file()]
    assert any(p.parent.name == 'foxglove' for p in sources)
    for source in sources:
        relative = source.relative_to(REPO_ROOT)
        assert (share / relative).read_bytes() == source.read_bytes(), relative


def test_every_console_script_has_a_ros2_run_executable():
    scripts = [entry_point.name
               for entry_point in importlib.metadata.distribution('fes_sim').entry_points
               if entry_point.group == 'console_scripts']
    assert scripts
    lib_dir = PREFIX / 'lib' / 'fes_sim'
    assert sorted(path.name for path in lib_dir.iterdir()) == sorted(scripts)
    for script in scripts:
        executable = lib_dir / script
        assert executable.is_file() and os.access(executable, os.X_OK), script
        assert executable.resolve() == (PREFIX / 'bin' / script).resolve(), script
