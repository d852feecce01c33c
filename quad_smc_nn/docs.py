"""
Generated documentation: the parameter tables and the nodes' default parameter files.

``python -m quad_smc_nn.docs`` rewrites every block between ``<!-- params:GROUP -->``
and ``<!-- /params -->`` of docs/parameters.md from the parameter specs, every
``<!-- node:NODE -->`` block from the groups that node declares, and config/NODE.yaml
(the ``--params-file`` of each node at its defaults). Tests fail if any of them drift.
"""

import os
import re
import sys

from quad_smc_nn.core.controllers import TUNING_GROUPS
from quad_smc_nn.core.node_params import NODE_GROUPS
from quad_smc_nn.core.params import markdown_table
from quad_smc_nn.core.scenario import GROUPS
from quad_smc_nn.ros.parameters import default_yaml, NODE_PARAMETERS

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PARAMETERS_DOC = os.path.join('docs', 'parameters.md')
BLOCK = re.compile(r'(<!-- (params|node):(\w+) -->\n)(.*?)(<!-- /\2 -->)', re.S)
TABLES = {g.GROUP or 'recorder': g for g in (*GROUPS, *NODE_GROUPS)}
CONFIG_NODES = ('quad_sim_node', 'trajectory_node', 'smc_nn_controller_node')


def node_summary(node: str) -> str:
    """Return which parameter groups a node declares and which may change at runtime."""
    lines = ['| group | declared | settable at runtime |', '|---|---|---|']
    for s in NODE_PARAMETERS[node]:
        declared = 'all' if s.names is None else ', '.join(f'`{n}`' for n in s.names)
        if s.cls in TUNING_GROUPS:
            declared = 'all, when `controller.kind` selects it'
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


def config_files():
    """Return {path relative to the repository: text} of the nodes' default parameter files."""
    return {os.path.join('config', f'{node}.yaml'): default_yaml(NODE_PARAMETERS[node])
            for node in CONFIG_NODES}


def main(argv=None):
    """Rewrite docs/parameters.md and config/*.yaml in place (or the given Markdown files)."""
    paths = (sys.argv[1:] if argv is None else argv) or [os.path.join(ROOT, PARAMETERS_DOC)]
    for path in paths:
        with open(path) as f:
            text = f.read()
        with open(path, 'w') as f:
            f.write(render(text))
    for relative, text in config_files().items():
        with open(os.path.join(ROOT, relative), 'w') as f:
            f.write(text)


if __name__ == '__main__':
    main()
