"""
Keep the README's parameter tables equal to the parameter specs.

``python -m quad_smc_nn.docs README.md`` rewrites every block between
``<!-- params:GROUP -->`` and ``<!-- /params -->`` from :mod:`quad_smc_nn.params`
and :mod:`quad_smc_nn.ros_params`, and every ``<!-- node:NODE -->`` block from the
groups that node declares; a test checks that the committed README needs no rewrite.
"""

import importlib
import re
import sys

from quad_smc_nn.params import GROUPS, markdown_table
from quad_smc_nn.ros_params import ControllerNodeParams, GraphParams, SimNodeParams

BLOCK = re.compile(r'(<!-- (params|node):(\w+) -->\n)(.*?)(<!-- /\2 -->)', re.S)
TABLES = {g.GROUP: g for g in (*GROUPS, GraphParams, SimNodeParams, ControllerNodeParams)}
NODES = {'quad_sim_node': 'quad_sim_node.node', 'trajectory_node': 'trajectory_node.node',
         'smc_nn_controller_node': 'smc_nn_controller_node.node'}


def node_summary(node: str) -> str:
    """Return which parameter groups a node declares and which may change at runtime."""
    specs = importlib.import_module(NODES[node]).PARAMETERS
    lines = ['| group | declared | settable at runtime |', '|---|---|---|']
    for s in specs:
        declared = 'all' if s.names is None else ', '.join(f'`{n}`' for n in s.names)
        runtime = ', '.join(f'`{n}`' for n in s.runtime) or '-'
        lines.append(f'| `{s.group}.*` | {declared} | {runtime} |')
    return '\n'.join(lines)


def render(text: str) -> str:
    """Return ``text`` with every parameter block regenerated."""
    def table(match):
        kind, name = match.group(2), match.group(3)
        body = markdown_table(TABLES[name]) if kind == 'params' else node_summary(name)
        return f'{match.group(1)}{body}\n{match.group(5)}'
    return BLOCK.sub(table, text)


def main(argv=None):
    """Rewrite the given Markdown files in place."""
    for path in (sys.argv[1:] if argv is None else argv):
        with open(path) as f:
            text = f.read()
        with open(path, 'w') as f:
            f.write(render(text))


if __name__ == '__main__':
    main()
