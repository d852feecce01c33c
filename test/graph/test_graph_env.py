"""The environment every graph process gets (quad_smc_nn.ros.dds.graph_env), without ROS."""

import os
import subprocess
import sys

from quad_smc_nn.ros import dds


def test_the_network_rule_and_the_domain_are_always_set():
    env = dds.graph_env(17, base={'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'})
    assert env['ROS_DOMAIN_ID'] == '17'
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    kept = dds.graph_env(17, base={'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'},
                         force_localhost=False)
    assert kept['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'


def test_one_openblas_thread_unless_the_user_chose():
    assert dds.graph_env(3, base={})['OPENBLAS_NUM_THREADS'] == '1'
    assert dds.graph_env(3, base={'OPENBLAS_NUM_THREADS': '4'})['OPENBLAS_NUM_THREADS'] == '4'


def test_a_process_started_with_it_runs_numpy_on_one_thread():
    """Its BLAS pool starts no thread of numpy's own (the process keeps its main thread)."""
    code = 'import os, numpy; print(len(os.listdir("/proc/self/task")))'
    base = {k: v for k, v in os.environ.items() if not k.startswith('OPENBLAS')}
    threads = subprocess.run([sys.executable, '-c', code], env=dds.graph_env(3, base=base),
                             capture_output=True, text=True, check=True, timeout=60)
    assert int(threads.stdout) == 1


def test_our_fast_dds_profile_unless_the_user_chose_one():
    assert dds.graph_env(3, base={})[dds.PROFILE_VARIABLES[0]] == dds.PROFILE
    mine = dds.graph_env(3, base={dds.PROFILE_VARIABLES[1]: '/my/profile.xml'})
    assert dds.PROFILE_VARIABLES[0] not in mine
    assert mine[dds.PROFILE_VARIABLES[1]] == '/my/profile.xml'
