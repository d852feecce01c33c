"""
Keep the README's parameter tables equal to the parameter specs.

``python -m quad_smc_nn.docs README.md`` rewrites every block between
``<!-- params:GROUP -->`` and ``<!-- /params -->`` from :mod:`quad_smc_nn.params`;
a test checks that the committed README needs no rewrite.
"""

import re
import sys

from quad_smc_nn.params import GROUPS, markdown_table

BLOCK = re.compile(r'(<!-- params:(\w+) -->\n)(.*?)(<!-- /params -->)', re.S)
TABLES = {g.GROUP: g for g in GROUPS}


def render(text: str) -> str:
    """Return ``text`` with every parameter block regenerated."""
    def table(match):
        group = TABLES[match.group(2)]
        return f'{match.group(1)}{markdown_table(group)}\n{match.group(4)}'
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
