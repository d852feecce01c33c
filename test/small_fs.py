"""
A size-limited filesystem for one command: a tmpfs in a mount namespace of its own.

``unshare --mount`` (and, for a user without root, ``--map-root-user``) gives the command
a private mount table, so the tmpfs is seen by it and its children only and vanishes
with them, whatever happens to the test; what it wrote is copied out at the end.
"""

import os
import shutil
import subprocess

SCRIPT = """size=$1; mnt=$2; out=$3; shift 3
mount -t tmpfs -o size="$size" tmpfs "$mnt" || exit 97
"$@"; rc=$?
cp -a "$mnt/." "$out/" 2>/dev/null
exit $rc
"""
NO_MOUNT = 97  # the exit code when no tmpfs could be mounted


def run(argv, size: str, mount_point: str, copy_to: str, timeout: float, env=None):
    """Run ``argv`` with a ``size`` tmpfs on ``mount_point``; return the CompletedProcess."""
    unshare = shutil.which('unshare')
    if unshare is None:
        raise RuntimeError('unshare (util-linux) is needed for a small filesystem')
    os.makedirs(mount_point, exist_ok=True)
    os.makedirs(copy_to, exist_ok=True)
    prefix = [unshare, '--mount'] + ([] if os.geteuid() == 0 else ['--map-root-user'])
    done = subprocess.run([*prefix, 'sh', '-c', SCRIPT, 'sh', size, mount_point, copy_to,
                           *argv], capture_output=True, text=True, timeout=timeout, env=env)
    if done.returncode == NO_MOUNT:
        raise RuntimeError(f'no tmpfs could be mounted here: {done.stderr.strip()}')
    return done
