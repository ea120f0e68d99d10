"""The tree passes ament's lint: flake8 with ament_flake8's configuration.

ament_flake8.ini (shipped by ros-jazzy-ament-flake8) sets the rules: 99
columns, Google import order, single quotes, the builtins and comprehensions
checks, and pep257 docstrings through flake8-docstrings with the codes that
ament_pep257's "ament" convention ignores (D100-D107, D203, D212, D404).

One addition, here so that the report names it: APPLICATION_IMPORT_NAMES:
imports are grouped standard library, third party, then ours (fes_sim, its
Gymnasium hook, the tests' and the benchmarks' helper modules); ament's file names no package,
so without it they would sort among the third-party imports. Every file is
checked in full.
"""

import configparser
from pathlib import Path
import subprocess
import sys

import ament_flake8

REPO = Path(__file__).resolve().parents[2]
AMENT_CONFIG = Path(ament_flake8.__file__).parent / 'configuration' / 'ament_flake8.ini'
# Everything that is ours; not third_party/, build/ or .venv/.
PATHS = ('fes_sim', 'fes_sim_gymnasium.py', 'test', 'bench', 'examples', *sorted(
    str(p.relative_to(REPO)) for p in (REPO / 'scripts').glob('*.py')))
APPLICATION_IMPORT_NAMES = ('bench_cli', 'fes_sim', 'fes_sim_gymnasium', 'foxglove_client',
                            'path_reference', 'process_helpers', 'recording_samples',
                            'ros_helpers')


def test_tree_passes_ament_flake8():
    config = configparser.ConfigParser()
    config.read(AMENT_CONFIG)
    ament_ignore = [c.strip() for c in config['flake8']['extend-ignore'].split(',')]
    command = [
        sys.executable, '-m', 'flake8', '--config', str(AMENT_CONFIG),
        '--application-import-names', ','.join(APPLICATION_IMPORT_NAMES),
        '--extend-ignore', ','.join(ament_ignore),
        *PATHS,
    ]
    result = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=120)
    report = (result.stdout + result.stderr).strip()
    assert result.returncode == 0, f'flake8 (ament configuration) reports:\n{report}'
