"""Writing files safely: atomic replacement with the user's permissions, locks, content hashes.

Every output comfusion writes goes through :func:`atomic_path`: a temporary file beside the
destination, flushed to disk, given the permissions a new file of the user would have (the
umask is honoured: ``tempfile.mkstemp`` alone would leave mode 0600), then renamed onto the
destination. An interrupted run never leaves a truncated file under a final name; the
temporary's name carries the writer's process id and host, so that a later write of the same
destination removes the temporaries of writers that died (kill -9) instead of leaving them.
:func:`file_lock` serialises writers of one file (an HDF5 study shared by two batches).
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import socket
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

__all__ = [
    "atomic_path",
    "file_lock",
    "file_sha256",
    "new_file_mode",
    "pid_alive",
    "remove_stale_temporaries",
    "writer_tag",
]


def new_file_mode() -> int:
    """Permission bits a new regular file gets from this process (0o666 less the umask)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie (Linux: /proc; else kill(pid, 0))."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as stream:
            return stream.read().rsplit(b")", 1)[1].split()[0] != b"Z"
    except OSError:
        return True


def writer_tag(pid: int | None = None) -> str:
    """``<pid>@<host>``: who writes a temporary (the host, because on a shared drive another
    machine's process ids mean nothing here)."""
    host = "".join(c if c.isalnum() or c == "-" else "-" for c in socket.gethostname()) or "host"
    return f"{os.getpid() if pid is None else pid}@{host}"


def remove_stale_temporaries(destination: str | Path) -> list[Path]:
    """Remove the temporaries of ``destination`` left by writers of this host that no longer
    run (``.<name>.<pid>@<host>.<random><suffix>``); returns what was removed."""
    destination = Path(destination)
    removed = []
    host = writer_tag().split("@", 1)[1]
    try:
        siblings = list(destination.parent.glob(f".{destination.name}.*@{host}.*"))
    except OSError:
        return removed
    for path in siblings:
        head = path.name[len(destination.name) + 2 :].split("@", 1)[0]
        if not head.isdigit() or path.name.endswith(".lock"):
            continue
        if int(head) != os.getpid() and not pid_alive(int(head)):
            with contextlib.suppress(OSError):
                path.unlink()
                removed.append(path)
    return removed


@contextlib.contextmanager
def atomic_path(destination: str | Path, suffix: str = ".part") -> Iterator[Path]:
    """Yield a temporary path beside ``destination``; when the block succeeds the file is
    fsynced, given the umask's permissions and renamed onto ``destination`` (atomic on one file
    system); when it fails (a full disk included) the temporary file is removed and the
    destination is untouched. Temporaries of dead writers of ``destination`` are removed first."""
    destination = Path(destination)
    destination.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(destination)
    handle, name = tempfile.mkstemp(
        prefix=f".{destination.name}.{writer_tag()}.", suffix=suffix, dir=destination.parent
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


@contextlib.contextmanager
def file_lock(path: str | Path, timeout_s: float = 600.0, on_wait=None) -> Iterator[None]:
    """Hold an exclusive lock on ``path`` (a lock file ``.<name>.lock`` beside it; flock, so it
    is released when the holder dies, even by kill -9). Waits for another holder up to
    ``timeout_s`` (``on_wait()`` is called once when it has to wait), then raises TimeoutError.
    Without fcntl (Windows) it does not lock."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield
        return
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lock = path.with_name(f".{path.name}.lock")
    descriptor = os.open(lock, os.O_RDWR | os.O_CREAT, new_file_mode())
    try:
        deadline = time.monotonic() + timeout_s
        waited = False
        while True:
            try:
                fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except OSError as error:
                if error.errno not in (errno.EAGAIN, errno.EACCES):
                    raise
                if time.monotonic() > deadline:
                    raise TimeoutError(f"{path} is locked by another writer") from None
                if not waited and on_wait is not None:
                    on_wait()
                waited = True
                time.sleep(0.1)
        yield
    finally:
        os.close(descriptor)  # releases the lock


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes (hex), to trace a result back to its source trial."""
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
