"""The writer's lock of a store: one run at a time writes it.

Internal: not part of the public API (see :mod:`hte_sweep`).

:func:`writer_lock` holds an OS lock (``flock``) on a file next to the store
for the whole run, or, where the file system has none, a lock file created
exclusively by ``link()``; the file records its holder (:class:`Holder`).
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import socket
import stat
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from hte_sweep.errors import EnvironmentFailure, InputError
from hte_sweep.store.layout import real_path
from hte_sweep.study.paths import ENVIRONMENT_ERRNOS


def lock_path(path: Path) -> Path:
    """The lock file of the store at ``path``: next to it, so that it outlives ``--overwrite``."""
    path = real_path(path)
    return path.with_name(f".{path.name}.lock")


@dataclass(frozen=True)
class Holder:
    """Who holds (or held) a store's lock, as its lock file says."""

    pid: int
    host: str
    since: str
    started: str | None = None  # the process's start time (where known), which a reused pid does not share

    def describe(self) -> str:
        return f"pid {self.pid} on host {self.host}, since {self.since}"

    def is_dead_here(self) -> bool:
        """True if this holder ran on this host and its process is gone (or its pid now belongs to
        a process that started at another time)."""
        if self.host != socket.gethostname():
            return False
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return True
        except PermissionError:  # alive, another user's
            pass
        now = process_start(self.pid)
        return self.started is not None and now is not None and now != self.started


def process_start(pid: int) -> str | None:
    """When the process ``pid`` started, as ``<boot id>:<clock ticks since boot>`` (Linux's /proc);
    None where that cannot be known."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as handle:
            fields = handle.read().rsplit(b")", 1)[1].split()
        with open("/proc/sys/kernel/random/boot_id") as handle:
            boot = handle.read().strip()
        return f"{boot}:{int(fields[19])}"  # starttime, the 22nd field of stat
    except (OSError, IndexError, ValueError):
        return None


def _read_holder(fd: int) -> Holder | None:
    try:
        data = json.loads(os.pread(fd, 4096, 0).decode() or "null")
        started = data.get("started")
        return Holder(
            int(data["pid"]), str(data["host"]), str(data["since"]), None if started is None else str(started)
        )
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return None


def _record() -> bytes:
    record = {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "since": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    if (started := process_start(os.getpid())) is not None:
        record["started"] = started
    return (json.dumps(record) + "\n").encode()


def _write_holder(fd: int) -> None:
    os.ftruncate(fd, 0)
    os.pwrite(fd, _record(), 0)
    os.fsync(fd)


def _busy(path: Path, key: str, holder: Holder | None, lock: Path) -> InputError:
    who = holder.describe() if holder else "another process"
    return InputError(
        f"{key}: {str(path)!r} is being written by another hte-sweep run ({who}); "
        f"wait for it to end or stop it (its lock: {str(lock)!r})"
    )


@contextmanager
def writer_lock(path: Path, key: str = "output", echo=print):
    """Hold the exclusive lock of the store at ``path`` for the block: one writer at a time.

    The lock is an OS lock (``flock``) on the file :func:`lock_path`, which
    records the holder's pid, host and start time. The kernel releases it
    when its process ends however it ends, so a killed run never blocks the
    next; a record left by such a run is reported and taken over. A second
    writer is refused with a ValueError naming the holder. Where the file
    system has no ``flock`` (some network file systems), the lock file is
    created exclusively instead (:func:`_acquire_exclusive`), and a leftover
    of a process that is gone from this host (its pid free, or taken by a
    process that started at another time) is taken over; one of another host
    has to be deleted by hand. Readers never take the lock. The directories
    made for the lock file are removed again if they are empty at the end
    (no store was made in them).
    """
    lock = lock_path(path)
    made = _missing_directories(lock.parent)
    try:
        try:
            fd, record = _acquire_flock(path, key, lock, echo), None
        except _NoFlock:
            fd, record = None, _acquire_exclusive(path, key, lock, echo)
        try:
            yield
        finally:
            try:
                # While still holding it: a waiting opener then retries on a new file. Without flock,
                # only the file this run made (another run may have taken over a lock thought stale).
                if record is None or lock.read_bytes() == record:
                    lock.unlink()
            except OSError:
                pass
            if fd is not None:
                os.close(fd)
    finally:
        for directory in made:  # the deepest first; one that holds anything stays, and so do its parents
            try:
                directory.rmdir()
            except OSError:
                break


def _missing_directories(directory: Path) -> list[Path]:
    """``directory`` and those of its parents that do not exist, the deepest first."""
    missing = []
    while not directory.exists() and directory != directory.parent:
        missing.append(directory)
        directory = directory.parent
    return missing


class _NoFlock(Exception):
    """The file system of the lock file does not support flock."""


def _open_lock(path: Path, key: str, lock: Path, flags: int) -> int:
    """The lock file opened with ``flags``, never through a symbolic link (which would have the
    record written to whatever it points to); InputError if it is not a regular file."""
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)  # where the store goes
        fd = os.open(lock, flags | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0), 0o644)
    except (FileExistsError, FileNotFoundError):  # another run created or removed it: the caller retries
        raise
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise _not_a_lock(path, key, lock, "a symbolic link") from None
        raise _lock_failure(path, key, lock, exc, "create") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise _not_a_lock(path, key, lock, "not a regular file")
    return fd


def _lock_failure(path: Path, key: str, lock: Path, exc: OSError, what: str) -> Exception:
    """EnvironmentFailure (a full disk, an I/O error) or InputError (the place cannot be written)."""
    kind = EnvironmentFailure if exc.errno in ENVIRONMENT_ERRNOS else InputError
    return kind(f"{key}: cannot {what} the lock file {str(lock)!r} of {str(path)!r}: {exc.strerror or exc}")


def _not_a_lock(path: Path, key: str, lock: Path, what: str) -> InputError:
    return InputError(
        f"{key}: the lock file {str(lock)!r} of {str(path)!r} is {what}; remove it "
        "(it is no hte-sweep lock) and run again"
    )


def _acquire_flock(path: Path, key: str, lock: Path, echo) -> int:
    while True:
        try:
            fd, created = _open_lock(path, key, lock, os.O_RDWR | os.O_CREAT | os.O_EXCL), True
        except FileExistsError:
            try:
                fd, created = _open_lock(path, key, lock, os.O_RDWR), False
            except FileNotFoundError:  # removed by its holder in between
                continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read_holder(fd)
            os.close(fd)
            raise _busy(path, key, holder, lock) from None
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL):
                if created:
                    lock.unlink(missing_ok=True)
                raise _NoFlock() from None
            raise
        try:
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if not same:  # the holder removed the file as we opened it: lock the new one
            os.close(fd)
            continue
        left = _read_holder(fd)
        try:
            _write_holder(fd)
        except OSError as exc:  # a full disk: no run holds the lock, so none is left
            lock.unlink(missing_ok=True)
            os.close(fd)
            raise _lock_failure(path, key, lock, exc, "write") from None
        if left is not None:
            echo(
                f"note: taking over the lock of {str(path)!r} that an earlier run left ({left.describe()}; "
                "it is no longer running)"
            )
        return fd


def _acquire_exclusive(path: Path, key: str, lock: Path, echo) -> bytes:
    """The lock file made where the file system has no flock: created whole by ``link()`` of a
    written temporary, which fails if a lock is there. A stale lock is taken over by renaming it
    aside and checking that what was moved is the very record found stale (another run may have
    taken it over in between): otherwise it is put back. Returns the record of the lock made (an
    inode number may be reused at once, a record names its process and time)."""
    for _ in range(10):
        mine, record = lock.with_name(f"{lock.name}.{os.getpid()}.new"), _record()
        try:
            fd = _open_lock(path, key, mine, os.O_RDWR | os.O_CREAT | os.O_TRUNC)
            try:
                os.write(fd, record)
                os.fsync(fd)
            finally:
                os.close(fd)
            os.link(mine, lock)
            return record
        except FileExistsError:
            pass
        except OSError as exc:
            raise _lock_failure(path, key, lock, exc, "write") from None
        finally:
            mine.unlink(missing_ok=True)
        try:
            fd = _open_lock(path, key, lock, os.O_RDONLY)
        except FileNotFoundError:
            continue
        try:
            holder, stale = _read_holder(fd), os.pread(fd, 4096, 0)
        finally:
            os.close(fd)
        if holder is None or not holder.is_dead_here():
            raise _busy(path, key, holder, lock)
        aside = lock.with_name(f"{lock.name}.{os.getpid()}.stale")
        try:
            os.rename(lock, aside)
        except FileNotFoundError:  # taken over and released in between
            continue
        if aside.read_bytes() != stale:  # another run's fresh lock: back where it was
            try:
                os.link(aside, lock)
            except FileExistsError:
                pass
            aside.unlink(missing_ok=True)
            continue
        aside.unlink(missing_ok=True)
        echo(
            f"note: taking over the lock of {str(path)!r} that an earlier run left ({holder.describe()}; "
            "it is no longer running)"
        )
    raise _busy(path, key, None, lock)
