"""Build the package in a throwaway colcon workspace, as a ROS 2 Jazzy workspace would."""

import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = 'quad_smc_nn'
EXECUTABLES = ('quad_sim_node', 'trajectory_node', 'smc_nn_controller_node', 'quad_study')
# Local state that is no part of the package source.
NOT_SOURCE = shutil.ignore_patterns(
    '.venv', '.git', 'build', 'install', 'log', 'results', '__pycache__', '.pytest_cache',
    '*.egg-info')


def _colcon():
    colcon = Path(sys.prefix) / 'bin' / 'colcon'
    if not colcon.exists():
        pytest.fail(f'{colcon} is missing: run ./setup.sh (requirements-dev.txt has colcon)')
    return str(colcon)


@pytest.mark.slow
def test_colcon_build_installs_ament_python_package(tmp_path):
    workspace = tmp_path / 'ws'
    shutil.copytree(ROOT, workspace / 'src' / PACKAGE, ignore=NOT_SOURCE)
    env = dict(os.environ, COLCON_HOME=str(tmp_path / 'colcon_home'),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.pop('COLCON_PREFIX_PATH', None)

    build = subprocess.run(
        [_colcon(), 'build', '--base-paths', 'src', '--event-handlers', 'console_direct-'],
        cwd=workspace, env=env, capture_output=True, text=True, timeout=240)
    assert build.returncode == 0, build.stdout + build.stderr

    prefix = workspace / 'install' / PACKAGE
    marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE
    assert marker.is_file()
    assert (prefix / 'share' / PACKAGE / 'package.xml').is_file()
    for name in EXECUTABLES:
        executable = prefix / 'lib' / PACKAGE / name
        assert executable.is_file() and os.access(executable, os.X_OK), executable

    sourced = subprocess.run(
        ['bash', '-c', 'source install/setup.bash && printenv AMENT_PREFIX_PATH'],
        cwd=workspace, env=env, capture_output=True, text=True, timeout=60)
    assert sourced.returncode == 0, sourced.stderr
    assert str(prefix) in sourced.stdout.strip().split(os.pathsep)
