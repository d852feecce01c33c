"""
Files written whole or not at all: a temporary file beside the target, then a rename.

A full disk, a write error or a stop in the middle leaves the old file (or none), never
a part of the new one (a 0-byte ``scenario.yaml`` was seen when the disk filled).
"""

import contextlib
import os
import secrets
from typing import Iterator, Union


@contextlib.contextmanager
def atomic_path(path: str) -> Iterator[str]:
    """
    Yield a temporary path beside ``path``; once the block ends without error, rename it.

    For writers that take a file name (matplotlib's savefig, numpy's savez): the
    temporary name keeps the target's extension, which such writers read the format from.
    """
    folder, name = os.path.split(os.path.abspath(path))
    stem, extension = os.path.splitext(name)
    for _ in range(100):  # a fresh name, with the mode an ordinary file gets (umask)
        temporary = os.path.join(folder, f'.{stem}.{secrets.token_hex(4)}.tmp{extension}')
        try:
            os.close(os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            break
        except FileExistsError:
            continue
    else:
        raise FileExistsError(f'no temporary name free beside {path}')
    try:
        yield temporary
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(temporary)
        raise


def atomic_write(path: str, content: Union[str, bytes]) -> None:
    """Write ``content`` (text as UTF-8) to ``path`` whole, or leave ``path`` as it was."""
    data = content.encode('utf-8') if isinstance(content, str) else content
    with atomic_path(path) as temporary:
        with open(temporary, 'wb') as stream:  # an error on write or close: no rename
            stream.write(data)


def remove_temporaries(folder: str) -> int:
    """Remove what writers killed mid-write left in ``folder`` (``.NAME.HEX.tmp*``); count."""
    removed = 0
    for name in os.listdir(folder) if os.path.isdir(folder) else ():
        if name.startswith('.') and '.tmp' in name:
            with contextlib.suppress(OSError):
                os.remove(os.path.join(folder, name))
                removed += 1
    return removed
