"""The README's Python examples run as written, from the repository's layout."""

import os
from pathlib import Path
import re
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parents[2]
README = REPO / 'README.md'


def python_blocks(text: str) -> list:
    """Every fenced ```python block of a Markdown text, in order."""
    return re.findall(r'^```python\n(.*?)^```$', text, flags=re.MULTILINE | re.DOTALL)


@pytest.fixture(scope='module')
def checkout(tmp_path_factory):
    """Lay out a directory like a checkout after `make demo`: config/ and a recording."""
    root = tmp_path_factory.mktemp('readme')
    (root / 'config').symlink_to(REPO / 'config')
    (root / 'out').mkdir()
    run = subprocess.run(
        [sys.executable, '-m', 'fes_sim.cli', 'run', 'config/swing_up.yaml', '--duration',
         '0.2', '--single-process', '--quiet', '--output', 'out/swing_up.mcap'],
        cwd=root, capture_output=True, text=True, timeout=300, env=dict(os.environ))
    assert run.returncode == 0, run.stderr
    return root


def test_the_readme_has_the_three_api_examples():
    blocks = python_blocks(README.read_text(encoding='utf-8'))
    assert len(blocks) == 3
    assert 'engine.run' in blocks[0] and 'Recording.open' in blocks[1]
    assert 'MuscleSet' in blocks[2]


@pytest.mark.parametrize('index', range(3))
def test_a_readme_example_runs_as_written(checkout, index):
    code = python_blocks(README.read_text(encoding='utf-8'))[index]
    run = subprocess.run([sys.executable, '-c', code], cwd=checkout, capture_output=True,
                         text=True, timeout=300, env=dict(os.environ))
    assert run.returncode == 0, run.stderr
    assert 'Traceback' not in run.stderr
