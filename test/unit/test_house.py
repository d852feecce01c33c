"""The house rules: imports point down, thin node folders, files a reader can hold in mind."""

import os
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MAX_LINES = 450


def _import_graph():
    import importlib.util
    spec = importlib.util.spec_from_file_location(
        'import_graph', os.path.join(ROOT, 'tools', 'import_graph.py'))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_imports_point_down():
    assert _import_graph().violations() == []


@pytest.mark.parametrize('node', _import_graph().NODES)
def test_a_node_folder_holds_only_its_ros_adapter(node):
    files = {f for f in os.listdir(os.path.join(ROOT, node)) if f.endswith('.py')}
    assert files <= {'__init__.py', '__main__.py', 'node.py'}, files


# A node is an adapter (issue 28): its rules live in quad_smc_nn/protocols/.
NODE_LINES = {'quad_sim_node': 300, 'smc_nn_controller_node': 250, 'trajectory_node': 200,
              'mcap_recorder_node': 250, 'live_view_node': 300}


@pytest.mark.parametrize('node', sorted(NODE_LINES))
def test_a_node_stays_an_adapter_in_size(node):
    with open(os.path.join(ROOT, node, 'node.py')) as stream:
        lines = sum(1 for _ in stream)
    assert lines <= NODE_LINES[node], f'{node}/node.py: {lines} lines, at most {NODE_LINES[node]}'


def test_no_source_file_is_over_450_lines():
    tracked = subprocess.run(['git', 'ls-files', '*.py'], cwd=ROOT, capture_output=True,
                             text=True, check=True).stdout.split()
    long = {}
    for path in tracked:
        with open(os.path.join(ROOT, path)) as stream:
            lines = sum(1 for _ in stream)
        if lines > MAX_LINES:
            long[path] = lines
    assert not long, long


def test_the_readme_is_a_front_door():
    with open(os.path.join(ROOT, 'README.md')) as stream:
        assert len(stream.read()) <= 16000
