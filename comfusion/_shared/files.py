"""Writing files safely: atomic replacement with the user's permissions, and content hashes.

Every output comfusion writes goes through :func:`atomic_path`: a temporary file beside the
destination, flushed to disk, given the permissions a new file of the user would have (the
umask is honoured: ``tempfile.mkstemp`` alone would leave mode 0600), then renamed onto the
destination. An interrupted run never leaves a truncated file under a final name.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "file_sha256", "new_file_mode"]


def new_file_mode() -> int:
    """Permission bits a new regular file gets from this process (0o666 less the umask)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


@contextlib.contextmanager
def atomic_path(destination: str | Path, suffix: str = ".part") -> Iterator[Path]:
    """Yield a temporary path beside ``destination``; when the block succeeds the file is
    fsynced, given the umask's permissions and renamed onto ``destination`` (atomic on one file
    system); when it fails the temporary file is removed and the destination is untouched."""
    destination = Path(destination)
    destination.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(
        prefix=f".{destination.name}.", suffix=suffix, dir=destination.parent
    )
    os.close(handle)
    temporary = Path(name)
    try:
        yield temporary
        with open(temporary, "rb+") as stream:
            os.fsync(stream.fileno())
        os.chmod(temporary, new_file_mode())
        os.replace(temporary, destination)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes (hex), to trace a result back to its source trial."""
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
