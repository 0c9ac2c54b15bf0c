"""Checks of an output path a user gives, made before anything is created, opened or started.

Internal: not part of the public API (see :mod:`hte_sweep`).

:func:`check_output_path` refuses, naming the key that gave the path
(``output``, ``--out``), a path that no file system can hold (a NUL byte, a
name or path too long), a symbolic link loop, and a path on a pseudo file
system such as ``/proc`` or ``/sys``, where nothing can be written whatever
the permissions say (root may pass every permission check there).
:func:`check_out_file` refuses a file to write inside a zarr store, and
:func:`written_whole` writes a file so that a reader never sees half of it
and the path keeps what it is (a link, a device, a FIFO).
"""

from __future__ import annotations

import errno
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from hte_sweep.errors import EnvironmentFailure, InputError
from hte_sweep.study.yamlio import brief

# File system types that hold no files of their own (Linux): writes fail or mean something else.
PSEUDO_FILESYSTEMS = frozenset(
    {
        "proc",
        "sysfs",
        "devtmpfs",
        "devpts",
        "cgroup",
        "cgroup2",
        "debugfs",
        "tracefs",
        "securityfs",
        "pstore",
        "bpf",
        "configfs",
        "fusectl",
        "mqueue",
        "binfmt_misc",
        "autofs",
        "efivarfs",
        "nsfs",
        "rpc_pipefs",
        "hugetlbfs",
        "selinuxfs",
    }
)
MOUNT_TABLE = "/proc/self/mountinfo"
# A store's name gets a prefix and suffix for the files next to it: ".<name>.removing" is the longest.
SIBLING_EXTRA = len("..removing")
PATH_CHARS = 160  # of a path quoted in a message


def _name_max(path: Path) -> int:
    """The longest file name (bytes) in the directory of ``path`` or its nearest existing ancestor."""
    for parent in (path, *path.parents):
        try:
            return os.pathconf(parent, "PC_NAME_MAX")
        except (OSError, ValueError):
            continue
    return 255


def _mounts() -> list[tuple[str, str]]:
    """(mount point, file system type) of every mount, from the mount table; [] where there is none."""
    try:
        with open(MOUNT_TABLE, encoding="utf-8", errors="replace") as table:
            lines = table.read().splitlines()
    except OSError:
        return []
    mounts = []
    for line in lines:
        left, sep, right = line.partition(" - ")
        fields, rest = left.split(), right.split()
        if sep and len(fields) >= 5 and rest:
            mounts.append((fields[4].replace("\\040", " "), rest[0]))
    return mounts


def filesystem_of(path: Path) -> tuple[str, str] | None:
    """(mount point, type) of the file system that holds ``path`` (absolute, resolved), if known."""
    best = None
    for point, kind in _mounts():
        inside = path == Path(point) or Path(point) in path.parents
        if inside and (best is None or len(point) >= len(best[0])):
            best = (point, kind)
    return best


def check_output_path(path, key: str, what: str = "a zarr store") -> Path:
    """``path`` made absolute with its symbolic links resolved; ValueError naming ``key`` if no
    ``what`` can be created there. Whether the place is writable is checked by the caller."""
    text = os.fspath(path)
    shown = brief(text, PATH_CHARS)
    if "\0" in text:
        raise InputError(f"{key}: {shown} holds a NUL byte, which no file name may hold")
    if not text:
        raise InputError(f"{key}: the path is empty")
    absolute = Path(os.path.abspath(text))
    name_max = _name_max(absolute)
    for part in absolute.parts[1:]:
        size = len(os.fsencode(part))
        extra = SIBLING_EXTRA if part == absolute.name else 0
        if size + extra > name_max:
            raise InputError(
                f"{key}: the file name {brief(part, 40)} is {size} bytes long; at most "
                f"{name_max - extra} are possible here"
            )
    try:
        real = absolute.resolve()
    except RuntimeError:  # Python < 3.13: "Symlink loop from ..."
        raise InputError(f"{key}: {shown} is a symbolic link loop") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InputError(f"{key}: {shown} is a symbolic link loop") from None
        raise InputError(f"{key}: {shown}: {exc.strerror}") from None
    try:
        os.stat(real)
    except FileNotFoundError:
        pass
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InputError(f"{key}: {shown} is a symbolic link loop") from None
        if exc.errno == errno.ENAMETOOLONG:
            raise InputError(f"{key}: {shown}: the path is too long") from None
        if exc.errno not in (errno.ENOTDIR, errno.EACCES):
            raise InputError(f"{key}: {shown}: {exc.strerror}") from None
    mount = filesystem_of(real)
    if mount is not None and mount[1] in PSEUDO_FILESYSTEMS:
        raise InputError(
            f"{key}: cannot create {what} at {shown}: {mount[0]} is a {mount[1]} pseudo file "
            "system, which holds no files; choose a directory on a disk"
        )
    return real


def store_holding(path) -> Path | None:
    """The outermost zarr store (a directory with a ``zarr.json``) that ``path`` lies inside, if any."""
    found = None
    for parent in Path(os.path.realpath(path)).parents:
        if (parent / "zarr.json").is_file():
            found = parent
    return found


def check_out_file(path, key: str = "--out") -> None:
    """A file to write at ``path``: its directory must exist, and it must be neither a directory nor
    inside a zarr store (whose files it would replace)."""
    if path is None:
        return
    if os.path.isdir(path):
        raise InputError(f"{key}: {path}: is a directory; give a file name")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise InputError(f"{key}: {path}: no such directory {parent}")
    check_outside_stores(path, key)


def check_outside_stores(path, key: str = "--out") -> None:
    """InputError naming ``key`` if ``path`` lies inside a zarr store."""
    holder = store_holding(path)
    if holder is not None:
        raise InputError(f"{key}: {path}: is inside the zarr store {holder}; choose a path outside it")


# A write that fails for want of space or of a working disk is the environment's failure, not the input's.
ENVIRONMENT_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EIO})


def write_failure(exc: OSError, path, key: str = "--out") -> Exception:
    """The one-line failure of a write to ``path``: EnvironmentFailure for a full disk or an I/O error
    (exit status 1), else InputError (the path cannot be written: exit status 2)."""
    kind = EnvironmentFailure if exc.errno in ENVIRONMENT_ERRNOS else InputError
    return kind(f"{key}: {path}: {exc.strerror or exc}")


@contextmanager
def written_whole(path) -> Iterator[Path]:
    """A temporary file to write for ``path``, which then takes its place: renamed over a regular file
    (or where there is none), so that no reader sees half of it; copied into anything else (a device,
    a FIFO), as the shell's ``>`` does, never replacing it. A symbolic link is followed and stays."""
    target = Path(os.path.realpath(path))
    try:
        regular = stat.S_ISREG(os.stat(target).st_mode)
    except FileNotFoundError:
        regular = True
    if regular:
        tmp = target.with_name(f"{target.name}.tmp-{os.getpid()}")
    else:
        handle, name = tempfile.mkstemp(prefix="hte-sweep-")
        os.close(handle)
        tmp = Path(name)
    try:
        yield tmp
        if regular:
            os.replace(tmp, target)
        else:
            with open(tmp, "rb") as source, open(target, "wb") as sink:
                shutil.copyfileobj(source, sink)
    finally:
        tmp.unlink(missing_ok=True)
