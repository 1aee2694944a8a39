#!/usr/bin/env python3
"""Rewrite the wheel builder's paths in the ROS wheels' exported CMake files.

The ros-* message wheels were built in a manylinux container and their exported
targets (<venv>/share/*/cmake/*.cmake) name that container's Python and numpy
include directories. CMake's generate step rejects non-existent include paths,
so every package that generates interfaces against them fails to configure.
This rewrites them to the paths of the interpreter running this script, which
must be the venv's python (it needs numpy). Idempotent: a second run changes
nothing. Usage: .venv/bin/python scripts/fix_wheel_cmake_paths.py [VENV]
"""
import glob
import os
import sys
import sysconfig

import numpy

BUILDER_PY_INCLUDE = '/opt/python/cp311-cp311/include/python3.11'
BUILDER_NUMPY_INCLUDE = \
    '/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include'


def main():
    venv = sys.argv[1] if len(sys.argv) > 1 else sys.prefix
    replacements = [
        (BUILDER_NUMPY_INCLUDE, numpy.get_include()),
        (BUILDER_PY_INCLUDE, sysconfig.get_paths()['include']),
    ]
    for _old, new in replacements:
        if not os.path.isdir(new):
            sys.exit(f'fix_wheel_cmake_paths: local path {new} does not exist')
    files = sorted(glob.glob(os.path.join(venv, 'share', '*', 'cmake', '*.cmake')))
    changed = 0
    for path in files:
        with open(path, encoding='utf-8') as f:
            text = f.read()
        new_text = text
        for old, new in replacements:
            new_text = new_text.replace(old, new)
        if new_text != text:
            tmp = path + '.tmp'
            with open(tmp, 'w', encoding='utf-8') as f:
                f.write(new_text)
            os.replace(tmp, path)
            changed += 1
    print(f'fix_wheel_cmake_paths: {changed} of {len(files)} CMake files changed')


if __name__ == '__main__':
    main()
