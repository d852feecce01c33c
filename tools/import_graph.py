"""
Print every import between the repository's packages, and check the house rules.

    .venv/bin/python tools/import_graph.py

Packages: the node folders, ``bringup_scripts`` and the library's subpackages
(``quad_smc_nn.core`` and so on). Rules (test/unit/test_house.py runs :func:`violations`):
the library never imports a node package or ``bringup_scripts``; node packages never
import each other; ``quad_smc_nn.core`` imports only the standard library, numpy and
itself (no rclpy, no files through yaml or mcap).
"""

import ast
import os
import sys
from typing import Dict, List, Set, Tuple

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NODES = ('quad_sim_node', 'trajectory_node', 'smc_nn_controller_node', 'mcap_recorder_node',
         'live_view_node')
SOURCES = NODES + ('bringup_scripts', 'quad_smc_nn')
CORE_ALLOWED = {'numpy', 'quad_smc_nn.core'}


def package_of(module: str) -> str:
    """Return the package a module belongs to (``quad_smc_nn.core``, ``bringup_scripts``)."""
    parts = module.split('.')
    if parts[0] == 'quad_smc_nn' and len(parts) > 1 and os.path.isdir(
            os.path.join(ROOT, 'quad_smc_nn', parts[1])):
        return '.'.join(parts[:2])
    return parts[0]


def imports() -> List[Tuple[str, str, str]]:
    """Return (file, importing package, imported module) for every import of the sources."""
    out = []
    for top in SOURCES:
        for folder, _, files in os.walk(os.path.join(ROOT, top)):
            for name in sorted(files):
                if not name.endswith('.py'):
                    continue
                path = os.path.join(folder, name)
                module = os.path.relpath(path, ROOT)[:-3].replace(os.sep, '.')
                with open(path) as stream:
                    tree = ast.parse(stream.read())
                for node in ast.walk(tree):
                    if isinstance(node, ast.Import):
                        out += [(module, package_of(module), a.name) for a in node.names]
                    elif isinstance(node, ast.ImportFrom) and node.module:
                        out.append((module, package_of(module), node.module))
    return out


def violations() -> List[str]:
    """Return one line per import that breaks the house rules."""
    bad = []
    for module, package, target in imports():
        where = package_of(target)
        root = target.split('.')[0]
        if package.startswith('quad_smc_nn') and where in (*NODES, 'bringup_scripts'):
            bad.append(f'{module}: the library imports {target}')
        if package in NODES and where in NODES and where != package:
            bad.append(f'{module}: a node package imports another ({target})')
        if package == 'quad_smc_nn.core' and root not in sys.stdlib_module_names and not any(
                target == a or target.startswith(a + '.') for a in CORE_ALLOWED):
            bad.append(f'{module}: the core imports {target}')
    return bad


def main() -> int:
    """Print the cross-package imports and the violations; return 1 if any."""
    edges: Dict[Tuple[str, str], Set[str]] = {}
    for module, package, target in imports():
        where = package_of(target)
        if where != package and (where in SOURCES or where.startswith('quad_smc_nn')):
            edges.setdefault((package, where), set()).add(module)
    for (a, b), modules in sorted(edges.items()):
        print(f'{a:24s} -> {b:24s} ({len(modules)} module{"s" if len(modules) > 1 else ""})')
    bad = violations()
    for line in bad:
        print('VIOLATION:', line)
    print(f'{len(bad)} violations')
    return 1 if bad else 0


if __name__ == '__main__':
    sys.exit(main())
