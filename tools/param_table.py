#!/usr/bin/env python3
"""Regenerate the parameter tables in docs/interfaces.md from the nodes' ParamSpec lists.

Tables sit between `<!-- params:MODULE:ATTR -->` and `<!-- /params -->` markers; this
rewrites each from the code, so the page cannot drift (test/docs checks it is current).

    source scripts/setup.sh && python tools/param_table.py docs/interfaces.md
"""
import importlib
from pathlib import Path
import re
import sys

BLOCK = re.compile(r'(<!-- params:([\w.]+):(\w+) -->\n)(.*?)(<!-- /params -->)', re.S)


def table(module: str, attr: str) -> str:
    obj = getattr(importlib.import_module(module), attr)
    specs = obj() if callable(obj) else obj
    rows = ['| parameter | default | allowed | set at runtime | meaning |', '|---|---|---|---|---|']
    for s in specs:
        default = s.default if not isinstance(s.default, float) else float(f'{s.default:.6g}')
        rows.append(f'| `{s.name}` | `{default!r}` | {s.allowed()} | {"yes" if s.dynamic else "no"} | '
                    f'{s.description} |')
    return '\n'.join(rows) + '\n'


def render(text: str) -> str:
    return BLOCK.sub(lambda m: m.group(1) + table(m.group(2), m.group(3)) + m.group(5), text)


def main():
    path = Path(sys.argv[1] if len(sys.argv) > 1 else 'docs/interfaces.md')
    text = path.read_text()
    new = render(text)
    path.write_text(new)
    print(f'{path}: {"updated" if new != text else "already current"}')


if __name__ == '__main__':
    main()
