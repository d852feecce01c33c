"""
A full disk: the bag is finalized with what was written, other files are whole or absent.

Each case runs in a tmpfs of a few MB in a mount namespace of its own (small_fs.py), a
real filesystem that really fills: no write is made to fail by hand.
"""

import json
import os
import sys
import textwrap

from mcap.reader import make_reader
from quad_smc_nn.bag import reader
import small_fs

WRITE_UNTIL_FULL = textwrap.dedent("""
    import json, sys
    from quad_smc_nn.bag.writer import BagWriter
    bag = BagWriter(sys.argv[1] + '/bag', chunk_size=64 * 1024)
    bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    written = refused = 0
    k = 0
    while refused < 10:  # the first refusal ends the writing; a few more must be refused too
        k += 1
        data = bytes([0, 1, 0, 0]) + k.to_bytes(4, 'little') + bytes(4) + bytes(500)
        if bag.write('/clock', data, k * 1000, k * 1000, k):
            written += 1
        else:
            refused += 1
    error = bag.write_error
    finalized = bag.close({'complete': 'false', 'gaps': '', 'write_error': error})
    print(json.dumps({'written': written, 'error': error, 'finalized': finalized,
                      'reserve_error': bag.reserve_error}))
""")

ATOMIC = textwrap.dedent("""
    import json, os, sys
    from quad_smc_nn.files import atomic_write
    root = sys.argv[1]
    with open(root + '/scenario.yaml', 'w') as f:
        f.write('old: 1\\n')
    with open(root + '/filler', 'wb', buffering=0) as f:  # the disk, full
        try:
            while True:
                f.write(bytes(65536))
        except OSError:
            pass
    outcome = {}
    try:
        atomic_write(root + '/scenario.yaml', 'new: 2\\n' * 100000)
    except OSError as error:
        outcome['atomic'] = error.errno
    try:
        with open(root + '/plain.yaml', 'w') as f:  # what a plain write leaves
            f.write('new: 2\\n' * 100000)
    except OSError as error:
        outcome['plain'] = error.errno
    os.remove(root + '/filler')
    print(json.dumps(outcome))
""")


def _run_python(code, tmp_path, size):
    mount = str(tmp_path / 'small')
    out = str(tmp_path / 'out')
    done = small_fs.run([sys.executable, '-c', code, mount], size, mount, out, timeout=120)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1]), out


def test_a_full_disk_ends_the_writing_and_the_bag_is_finalized(tmp_path):
    result, out = _run_python(WRITE_UNTIL_FULL, tmp_path, '2m')
    assert result['reserve_error'] == ''
    assert 'No space left on device' in result['error'] and result['finalized'], result
    bag = os.path.join(out, 'bag')
    assert sorted(os.listdir(bag)) == ['bag_0.mcap', 'metadata.yaml']  # no reserve left
    # Every reader reads every message written, and nothing else.
    info = reader.summary(bag)
    assert info['finalized'] and info['topics']['/clock']['count'] == result['written']
    assert info['record']['write_error'] == result['error']
    with open(os.path.join(bag, 'bag_0.mcap'), 'rb') as stream:
        mcap = make_reader(stream)
        assert mcap.get_summary().statistics.message_count == result['written']
        assert sum(1 for _ in mcap.iter_messages()) == result['written']
    from rosbags.rosbag2 import Reader
    with Reader(bag) as rosbag:
        assert sum(1 for _ in rosbag.messages()) == result['written'] == rosbag.message_count
    assert result['written'] > 1000  # the disk was not full from the start


def test_files_are_written_whole_or_not_at_all(tmp_path):
    result, out = _run_python(ATOMIC, tmp_path, '1m')
    assert result == {'atomic': 28, 'plain': 28}  # ENOSPC both times
    with open(os.path.join(out, 'scenario.yaml')) as stream:
        assert stream.read() == 'old: 1\n'  # the old file, untouched
    assert os.path.getsize(os.path.join(out, 'plain.yaml')) < 700000  # a plain write: cut
    assert [n for n in os.listdir(out) if '.tmp' in n] == []  # no temporary left behind
