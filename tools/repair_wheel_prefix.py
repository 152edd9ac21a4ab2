#!/usr/bin/env python3
"""Repair the ROS 2 PyPI wheels' exported CMake and ament-index files inside a venv.

The wheels were built under /opt/python/cp311-cp311; their CMake config files and
ament-index parent-prefix markers still point there. This rewrites every such path
to this venv (prefix, Python headers, numpy headers). Idempotent: a second run finds
nothing to change. Run it after every pip install into the venv.
"""
import os
import sys
import sysconfig
from pathlib import Path

BUILDER_PREFIX = '/opt/python/cp311-cp311'


def replacements():
    import numpy  # the venv's numpy, which the generated Python extensions build against
    prefix = sys.prefix
    builder_py = f'{BUILDER_PREFIX}/include/python{sys.version_info.major}.{sys.version_info.minor}'
    builder_np = f'{BUILDER_PREFIX}/lib/python{sys.version_info.major}.{sys.version_info.minor}' \
        '/site-packages/numpy/_core/include'
    # Most specific first: the generic prefix rewrite must not pre-empt these.
    return [
        (builder_np, numpy.get_include()),
        (builder_py, sysconfig.get_paths()['include']),
        (BUILDER_PREFIX, prefix),
    ]


def candidate_files(prefix: Path):
    for top in (prefix / 'share', prefix / 'lib' / 'cmake'):
        if not top.is_dir():
            continue
        for root, _dirs, files in os.walk(top):
            for name in files:
                if name.endswith('.cmake') or name.endswith('.cmake.in') or 'resource_index' in root:
                    yield Path(root) / name


def main() -> int:
    prefix = Path(sys.prefix)
    if prefix == Path(sys.base_prefix):
        print('repair_wheel_prefix: not running inside a venv; refusing to edit', file=sys.stderr)
        return 2
    subs = replacements()
    changed = 0
    for path in candidate_files(prefix):
        try:
            text = path.read_text()
        except (UnicodeDecodeError, OSError):
            continue
        if BUILDER_PREFIX not in text:
            continue
        for old, new in subs:
            text = text.replace(old, new)
        path.write_text(text)
        changed += 1
    print(f'repair_wheel_prefix: {changed} file(s) rewritten under {prefix}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
