"""The README's parameter tables are generated from the specs and must not drift."""

import os

from quad_smc_nn.docs import render

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_readme_parameter_tables_match_the_specs():
    with open(os.path.join(ROOT, 'README.md')) as f:
        text = f.read()
    assert '<!-- params:controller -->' in text
    assert render(text) == text, 'run: python -m quad_smc_nn.docs README.md'
