"""docs/bad_input.md keeps one test per row: every row names a test that exists."""

import ast
from pathlib import Path
import re

REPO = Path(__file__).resolve().parents[2]
DOC = REPO / 'docs' / 'bad_input.md'
DEFAULT_FILES = {range(1, 17): 'test/unit/test_guard.py',
                 range(17, 100): 'test/system/test_bad_input.py'}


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
    assert numbers == list(range(1, len(numbers) + 1)) and len(numbers) >= 20
    for number, reference in found:
        path, _, name = reference.rpartition('::')
        if not path:
            path = next(f for r, f in DEFAULT_FILES.items() if number in r)
        name = name.split('[')[0]
        names = functions_of(REPO / path)
        if name.endswith('...'):
            assert any(n.startswith(name[:-3]) for n in names), (number, reference)
        else:
            assert name in names, (number, reference)
        if path.endswith(('test_guard.py', 'test_bad_input.py')):
            # test_row_NN_... or test_rows_NN_MM_... (one test id per row, by parameter)
            span = re.match(r'test_rows?_(\d+)(?:_(\d+))?_', name)
            assert span, (number, name)
            first = int(span.group(1))
            assert first <= number <= int(span.group(2) or first), (number, name)
