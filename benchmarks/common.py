"""What the graph benchmarks share: the environment of their ROS processes, arguments."""

import os
import subprocess

from quad_smc_nn.ros import dds

dds.use_profile(os.environ)  # the benchmarks' own participants too
PAPER = {f'disturbance.gain_{k}': '0.8' for k in 'abcd'}


def env(domain: int) -> dict:
    """Return the environment of a benchmark process in ``domain`` (loopback only)."""
    return dds.graph_env(domain)


def stop(processes, timeout: float = 10.0):
    """Terminate the processes, then kill what has not exited within ``timeout`` s."""
    for p in processes:
        p.terminate()
    for p in processes:
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def make_venv(venv, requirements, log) -> int:
    """
    Create the venv of an optional benchmark and install its pinned requirements.

    ``python3 -m venv venv``, then ``pip install -r requirements``; ``log`` gets the
    progress lines. Return the exit code.
    """
    log(f'creating {venv}')
    code = subprocess.call(['python3', '-m', 'venv', str(venv)])
    if code == 0:
        code = subprocess.call([os.path.join(str(venv), 'bin', 'pip'), 'install', '-q', '-r',
                                str(requirements)])
    log('done' if code == 0 else f'failed (exit {code})')
    return code
