"""Generated documentation must not drift: the parameter tables and the nodes' YAML files."""

import os

import pytest
from quad_smc_nn import docs
from quad_smc_nn.bag.writer import COMPRESSIONS
from quad_smc_nn.core.node_params import COMPRESSIONS as RECORDER_COMPRESSIONS

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_parameter_tables_match_the_specs():
    with open(os.path.join(ROOT, docs.PARAMETERS_DOC)) as f:
        text = f.read()
    for block in ('params:controller', 'params:recorder', 'node:quad_sim_node'):
        assert f'<!-- {block} -->' in text
    assert docs.render(text) == text, 'run: python -m quad_smc_nn.docs'


@pytest.mark.parametrize('relative, text', sorted(docs.config_files().items()))
def test_config_files_equal_the_generated_yaml(relative, text):
    with open(os.path.join(ROOT, relative)) as f:
        assert f.read() == text, f'{relative} drifted: run python -m quad_smc_nn.docs'


def test_the_recorder_offers_the_writers_compressions():
    assert set(RECORDER_COMPRESSIONS) == set(COMPRESSIONS)


@pytest.mark.parametrize('relative', ['pyproject.toml', 'my_pd/controller.py',
                                      'tests/test_my_pd.py'])
def test_the_plugin_walkthrough_shows_the_example_package_as_it_is(relative):
    """docs/plugins.md's files are examples/my_pd's, which CI installs and tests."""
    with open(os.path.join(ROOT, 'examples', 'my_pd', relative)) as f:
        text = f.read()
    with open(os.path.join(ROOT, 'docs', 'plugins.md')) as f:
        page = f.read()
    assert f'\n{text}```\n' in page
