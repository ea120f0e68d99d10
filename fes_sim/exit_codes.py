"""The exit codes of every fes-sim command, and the one wrapper that maps errors to them.

README "Exit codes" lists them; test/system/test_exit_codes.py runs each row.
"""

import argparse
import os
import sys
from typing import Callable, Optional, Sequence

SUCCESS = 0
FAILED = 1          # the run failed, a file could not be read or written, a module is missing
BAD_INPUT = 2       # bad usage or bad input, refused before anything runs
INTERRUPTED = 130   # 128 + SIGINT
BROKEN_PIPE = 141   # 128 + SIGPIPE
TERMINATED = 143    # 128 + SIGTERM


def run_command(prog: str, action: Callable[[argparse.Namespace], int],
                args: 'argparse.Namespace | None' = None, *,
                parser: Optional[argparse.ArgumentParser] = None,
                argv: Optional[Sequence[str]] = None) -> int:
    """Run ``action(args)`` and return its exit code, or the code of what it raised.

    With ``parser``, the arguments are ``parser.parse_args(argv)`` (default
    sys.argv[1:]): its usage error returns BAD_INPUT, ``--help`` SUCCESS.
    ValueError (bad input) gives BAD_INPUT, OSError and ImportError FAILED,
    each as one line ``prog: error: ...`` on stderr; Ctrl-C INTERRUPTED; a
    reader that went away (``fes-sim info RUN.mcap | head``) BROKEN_PIPE,
    quietly, as shell tools do.
    """
    if parser is not None:
        try:
            args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
        except SystemExit as stop:
            # argparse has printed the usage and its message (exit 2) or the help (0).
            return int(stop.code) if isinstance(stop.code, int) else BAD_INPUT
    try:
        return action(args)
    except ValueError as err:
        print(f'{prog}: error: {err}', file=sys.stderr)
        return BAD_INPUT
    except BrokenPipeError:
        # No second error at exit: stdout goes nowhere from now on.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return BROKEN_PIPE
    except (OSError, ImportError) as err:
        print(f'{prog}: error: {err}', file=sys.stderr)
        return FAILED
    except KeyboardInterrupt:
        print(f'{prog}: interrupted', file=sys.stderr)
        return INTERRUPTED
