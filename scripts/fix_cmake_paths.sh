#!/usr/bin/env bash
# Point the ROS wheels' exported CMake files at this machine's Python.
#
# The wheels were built in a manylinux container; their share/**/*.cmake
# files name that container's Python include directory and numpy include
# directory. Building any interface package (msg_defs/) against them fails
# until they name this interpreter's. Running it again changes nothing.
#
# Usage: scripts/fix_cmake_paths.sh VENV
set -euo pipefail

venv=${1:?usage: $0 VENV}

"$venv/bin/python" - "$venv" <<'PY'
import pathlib
import re
import sys
import sysconfig

import numpy

venv = pathlib.Path(sys.argv[1])
python_include = sysconfig.get_paths()['include']
numpy_include = numpy.get_include()
# The numpy path comes first: the Python include path is its prefix's sibling,
# and the numpy pattern swallows any build-machine site-packages prefix.
patterns = [
    (re.compile(r'/[^";$]*/site-packages/numpy/_core/include'), numpy_include),
    (re.compile(r'/opt/python/cp311-cp311/include/python3\.11'), python_include),
]
changed = 0
for path in sorted((venv / 'share').rglob('*.cmake')):
    text = path.read_text()
    new = text
    for pattern, replacement in patterns:
        new = pattern.sub(lambda _match: replacement, new)
    if new != text:
        path.write_text(new)
        changed += 1
print(f'fix_cmake_paths: rewrote {changed} CMake file(s) '
      f'(python include {python_include}, numpy include {numpy_include})')
PY
