#!/usr/bin/env python3
"""Print the Markdown parameter table of a node from its ParamSpec list (for docs/interfaces.md).

    python tools/param_table.py tiltwing_sim.sim_node:NODE_PARAMS
    python tools/param_table.py tiltwing_sim.sim_node:physical_param_specs
"""
import importlib
import sys


def main():
    mod, attr = sys.argv[1].split(':')
    obj = getattr(importlib.import_module(mod), attr)
    specs = obj() if callable(obj) else obj
    print('| parameter | default | allowed | runtime | meaning |')
    print('|---|---|---|---|---|')
    for s in specs:
        print(f'| `{s.name}` | `{s.default!r}` | {s.allowed()} | {"yes" if s.dynamic else "start-up"} | '
              f'{s.description} |')


if __name__ == '__main__':
    main()
