"""The README's Python examples run as written, from the repository's layout."""

import re
import shutil

import pytest

from process_helpers import REPO

README = REPO / 'README.md'


def python_blocks(text: str) -> list:
    """Every fenced ```python block of a Markdown text, in order."""
    return re.findall(r'^```python\n(.*?)^```$', text, flags=re.MULTILINE | re.DOTALL)


@pytest.fixture(scope='module')
def checkout(tmp_path_factory, swing_up_single):
    """Lay out a directory like a checkout after `make demo`: config/ and a recording.

    The recording: the session's swing-up (test/system/conftest.py).
    """
    root = tmp_path_factory.mktemp('readme')
    (root / 'config').symlink_to(REPO / 'config')
    (root / 'out').mkdir()
    shutil.copyfile(swing_up_single, root / 'out' / 'swing_up.mcap')
    return root


def test_the_readme_has_the_three_api_examples():
    blocks = python_blocks(README.read_text(encoding='utf-8'))
    assert len(blocks) == 3
    assert 'engine.run' in blocks[0] and 'Recording.open' in blocks[1]
    assert 'MuscleSet' in blocks[2]


@pytest.mark.parametrize('index', range(3))
def test_a_readme_example_runs_as_written(checkout, monkeypatch, index):
    """Each example as a script of its own (fresh globals), in the checkout's directory."""
    code = python_blocks(README.read_text(encoding='utf-8'))[index]
    monkeypatch.chdir(checkout)
    exec(compile(code, f'{README.name}, example {index + 1}', 'exec'), {'__name__': '__main__'})
