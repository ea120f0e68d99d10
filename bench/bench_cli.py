"""What the benchmark scripts share when run on their own: options and the JSON file."""

import argparse
import json
from typing import Any, Callable, Optional


def write_json(path: Optional[str], key: str, figures: Any) -> None:
    """Write ``{key: figures}`` to ``path`` as JSON (nothing if path is None)."""
    if path:
        with open(path, 'w') as out:
            json.dump({key: figures}, out, indent=2)


def repeats_and_steps_main(doc: str, measure: Callable[[int, int], Any], repeats: int,
                           steps: int) -> None:
    """Parse ``--repeats`` and ``--steps`` (defaults given) and call measure(repeats, steps)."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=repeats)
    parser.add_argument('--steps', type=int, default=steps)
    args = parser.parse_args()
    measure(args.repeats, args.steps)


def repeats_main(doc: str, measure: Callable[[int], Any], key: str, repeats: int) -> None:
    """Parse ``--repeats`` (default given) and ``--json``; write measure(repeats) under ``key``."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=repeats)
    parser.add_argument('--json', help='write the figures to this JSON file')
    args = parser.parse_args()
    write_json(args.json, key, measure(args.repeats))
