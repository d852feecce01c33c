"""
Every command of the README's command table runs, in a short form, as documented.

The rows between ``<!-- commands`` and ``<!-- /commands -->`` are read from the
README itself, so a documented command cannot rot: each is run with its own
arguments plus a few that keep it short (a 2 s flight, one trajectory, one seed,
an output folder), and must exit 0. ``BAG`` is a bag an earlier row recorded;
``ros2 run quad_smc_nn NODE`` (no ros2 in the wheels) runs the same executable,
which must come up and stop cleanly on SIGINT.
"""

import os
from pathlib import Path
import re
import shlex
import signal
import subprocess
import sys
import time

import graph_harness as gh
import pytest

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
SHORT = {
    ('quad_bringup', 'run'): ['--duration', '2', '--quiet', '--no-plots'],
    ('quad_bringup', 'study'): ['--duration', '1', '--trajectories', 'circle', '--quiet',
                                '--no-plots'],
    ('quad_study', '--offline'): ['--duration', '2', '--trajectories', 'circle', '--no-plots'],
    ('quad_study', '--robustness'): ['--seeds', '1', '--replay', '1', '--duration', '11',
                                     '--trajectories', 'circle', '--no-plots'],
    ('quad_tune', '--controller'): ['--trials', '2', '--duration', '11', '--trajectories',
                                    'circle', '--kinds', 'nominal', '--train-seeds', '1',
                                    '--holdout-seeds', '1', '--no-plots'],
}
SCENARIO = 'sim:\n  duration: 2\ncontroller:\n  kind: pid\n'


def readme_commands():
    text = (ROOT / 'README.md').read_text()
    block = text.split('<!-- commands')[1].split('<!-- /commands -->')[0]
    return [m.group(1) for m in re.finditer(r'^\| `([^`]+)` \|', block, re.M)]


def test_the_readme_has_the_command_table():
    commands = readme_commands()
    programs = {shlex.split(c)[0] for c in commands}
    assert {'quad_bringup', 'quad_study', 'quad_tune', 'quad_eval', 'quad_bag',
            'ros2'} <= programs


def _short_form(argv, tmp_path, n):
    program, first = argv[0], argv[1]
    extra = list(SHORT.get((program, first), []))
    if program in ('quad_bringup', 'quad_study', 'quad_tune'):
        extra += ['--out', str(tmp_path / f'out{n}')]
    return argv + extra


def _run_node_by_hand(argv, env):
    """Start ``ros2 run``'s executable; it comes up, then stops cleanly on SIGINT."""
    assert argv[:3] == ['ros2', 'run', 'quad_smc_nn'], argv
    proc = subprocess.Popen([str(BIN / argv[3]), *argv[4:]], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    lines = []
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not any('waiting for' in x for x in lines):
            line = proc.stdout.readline()
            assert line or proc.poll() is None, ''.join(lines)
            lines.append(line)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, ''.join(lines)


@pytest.mark.slow
def test_every_readme_command_runs(tmp_path):
    env = gh.node_env(gh.next_domain())
    (tmp_path / 'my.yaml').write_text(SCENARIO)
    bag = None
    for n, command in enumerate(readme_commands()):
        argv = shlex.split(command)
        if argv[0] == 'ros2':
            _run_node_by_hand(argv, env)
            continue
        if 'BAG' in argv:
            assert bag is not None, 'no earlier row recorded a bag'
            argv = [bag if a == 'BAG' else a for a in argv]
        argv = [str(tmp_path / f'export{n}') if a == 'DIR' else a for a in argv]
        argv = _short_form(argv, tmp_path, n)
        proc = subprocess.run([str(BIN / argv[0]), *argv[1:]], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, f'{command}\n{proc.stderr[-3000:]}'
        if argv[:2] == ['quad_bringup', 'run'] and bag is None:
            bag = str(tmp_path / f'out{n}' / 'bag')
            assert os.path.isdir(bag)
