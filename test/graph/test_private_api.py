"""
The private rclpy API and the ctypes take (quad_smc_nn/ros/take.py) against this rclpy and rmw.

``raw_reader`` builds an rcl subscription through ``_rclpy.Subscription`` and
``SourceTaker`` calls ``rcl_take_serialized_message`` with a ``rmw_message_info_t`` laid
out by hand: an rclpy or rmw upgrade can break either without a word. This flies one
message through both in a process of its own (real DDS, loopback) and fails in one line
that names what broke.
"""

import json
import subprocess
import sys

from domains import next_domain
from quad_smc_nn.ros import dds

SCRIPT = r"""
import json, sys, time
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from quad_smc_nn.ros.take import available, raw_reader, SourceTaker
step = 'rclpy.init'
try:
    rclpy.init()
    node = rclpy.create_node('private_api_check')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    publisher = node.create_publisher(String, '/private_api_check', qos)
    step = 'raw_reader (_rclpy.Subscription)'
    plain = raw_reader(node, String, '/private_api_check', qos)
    sourced = raw_reader(node, String, '/private_api_check', qos)
    step = 'take.available (rcl and rcutils through ctypes)'
    assert available(), 'rcl or rcutils not callable'
    taker = SourceTaker(sourced)
    deadline = time.monotonic() + 10.0
    while plain.get_publisher_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.01)
    publisher.publish(String(data='hello'))
    step = 'take_message (rclpy private, raw)'
    got = None
    while got is None and time.monotonic() < deadline:
        got = plain.take_message(String, True)
        time.sleep(0.01)
    assert got is not None, 'nothing taken in 10 s'
    data, info = got
    step = 'SourceTaker.take (rcl_take_serialized_message, rmw_message_info_t)'
    sourced_got = None
    while sourced_got is None and time.monotonic() < deadline:
        sourced_got = taker.take()
        time.sleep(0.01)
    assert sourced_got is not None, 'nothing taken in 10 s'
    gid = bytes(node.get_publishers_info_by_topic('/private_api_check')[0].endpoint_gid)
    print(json.dumps({'raw': data.hex(), 'sequence': info['publication_sequence_number'],
                      'sourced': sourced_got[0].hex(), 'gid_matches': sourced_got[1] == gid,
                      'sourced_sequence': sourced_got[2],
                      'stamps': [taker.source_timestamp > 0, taker.received_timestamp > 0]}))
    taker.close()
except Exception as error:
    print(json.dumps({'broken': f'{step}: {type(error).__name__}: {error}'}))
"""


def test_the_private_rclpy_calls_and_the_ctypes_take_work_with_this_rclpy():
    done = subprocess.run([sys.executable, '-c', SCRIPT], env=dds.graph_env(next_domain()),
                          capture_output=True, text=True, timeout=120)
    lines = [x for x in done.stdout.splitlines() if x.startswith('{')]
    assert lines, f'quad_smc_nn/ros/take.py: the check did not run: {done.stderr[-500:]}'
    result = json.loads(lines[-1])
    assert 'broken' not in result, (f'quad_smc_nn/ros/take.py no longer works with this '
                                    f'rclpy/rmw: {result.get("broken")}')
    assert result['raw'] == result['sourced'] and result['raw'].endswith(b'hello\0'.hex())
    assert result['sequence'] == 1 and result['sourced_sequence'] == 1
    assert result['gid_matches'] and result['stamps'] == [True, True]
