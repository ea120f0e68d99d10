"""docs/bad_input.md keeps one test per row: every row names a test that exists."""

import ast
from pathlib import Path
import re

REPO = Path(__file__).resolve().parents[2]
DOC = REPO / 'docs' / 'bad_input.md'
# Where a test named without a file is (the document's introduction says so).
DEFAULT_FILES = ('test/unit/test_guard.py', 'test/system/test_bad_input.py')


def functions_of(path: Path) -> set:
    tree = ast.parse(path.read_text())
    return {node.name for node in tree.body if isinstance(node, ast.FunctionDef)}


def rows():
    for line in DOC.read_text().splitlines():
        match = re.match(r'\| (\d+) \|.*\| `([^`]+)` \|$', line)
        if match:
            yield int(match.group(1)), match.group(2)


def test_every_row_names_an_existing_test():
    found = list(rows())
    numbers = [n for n, _ in found]
    # The row numbers index the document: consecutive, from 1.
    assert numbers == list(range(1, len(numbers) + 1)) and len(numbers) >= 20
    for number, reference in found:
        path, _, name = reference.rpartition('::')
        name = name.split('[')[0]
        assert name.startswith('test_') and not name.endswith('...'), (number, reference)
        if path:
            assert name in functions_of(REPO / path), (number, reference)
        else:
            holders = [f for f in DEFAULT_FILES if name in functions_of(REPO / f)]
            assert len(holders) == 1, (number, reference, holders)
