"""What the benchmark scripts share when run on their own: options and the JSON file."""

import argparse
import json
import os
from pathlib import Path
import sys
from typing import Any, Callable, Optional

REPO_ROOT = Path(__file__).resolve().parents[1]


def loopback_dds(domain_id: int) -> Path:
    """Keep DDS on this host, on ``domain_id``, unless the caller chose; return the repo root.

    Sets the defaults fes_sim.ros.dds sets (loopback discovery, the repository's
    Fast DDS profile) and ROS_DOMAIN_ID, each only where the environment has
    none, for this process and the runs it starts; puts the repository first
    on sys.path.
    """
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE',
                          str(REPO_ROOT / 'config' / 'fastdds_localhost.xml'))
    os.environ.setdefault('ROS_DOMAIN_ID', str(domain_id))
    if str(REPO_ROOT) not in sys.path:
        sys.path.insert(0, str(REPO_ROOT))
    return REPO_ROOT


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
