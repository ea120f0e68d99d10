"""Running fes-sim and other programs as separate processes in the system tests."""

import subprocess


def finish(process: subprocess.Popen, timeout_s: float) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``process``; killed if it runs past ``timeout_s``."""
    try:
        out, err = process.communicate(timeout=timeout_s)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    return process.returncode, out, err
