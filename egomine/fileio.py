"""Bytes on disk: canonical JSON, content hashes and atomic writes.

The floor the engine, the dataset readers (``egomine.io``) and the shards stand on: it imports
nothing of egomine but its errors. Canonical JSON and sha256 make the store's keys and object
names, so their bytes must never change (tests/engine/test_demo_keys.py pins the demo's keys).

Every write goes to a unique temporary file (``.tmp-*``) in the destination folder, is flushed and
fsynced (or, inside ``deferred_sync``, made durable with the rest of its scope), then renamed into
place, so a reader sees either nothing or the whole file; a killed
writer leaves only a ``.tmp-`` file, which ``Store.scrub`` removes. Files get the mode the umask
gives (``0o666 & ~umask``), so a group-shared store stays readable by the group. A write that
fails (disk full, read-only folder) raises ``StoreError`` naming the path and leaves no partial
file behind.
"""

from __future__ import annotations

import ctypes
import errno
import functools
import hashlib
import json
import math
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path
from typing import Any

from egomine.errors import StoreError

TMP_PREFIX = ".tmp-"  # what a write in flight (or a killed writer's leftover) is named


def _valid(obj: Any) -> bool:
    """Whether ``obj`` has a canonical form (finite floats, string keys), without building paths:
    records hold tens of thousands of numbers, and ``_check``'s messages are only needed on failure."""
    stack = [obj]
    while stack:
        o = stack.pop()
        t = type(o)
        if t is float:
            if not math.isfinite(o):
                return False
        elif t is dict:
            for k in o:
                if type(k) is not str:
                    return False
            stack.extend(o.values())
        elif t is list or t is tuple:
            stack.extend(o)
        elif isinstance(o, float | dict | list | tuple):  # subclasses: the slow path decides
            return False
    return True


def _check(obj: Any, path: str = "$") -> None:
    # NaN/inf have no canonical JSON form; a key built from them would not be stable.
    if isinstance(obj, float) and not math.isfinite(obj):
        raise ValueError(f"{path}: non-finite number {obj!r} cannot enter a canonical key")
    if isinstance(obj, dict):
        for k, v in obj.items():
            if not isinstance(k, str):
                raise ValueError(f"{path}: key {k!r} is not a string")
            _check(v, f"{path}.{k}")
    elif isinstance(obj, list | tuple):
        for i, v in enumerate(obj):
            _check(v, f"{path}[{i}]")


def canonical_json(obj: Any) -> bytes:
    """Sorted keys, no whitespace, UTF-8: the same value always gives the same bytes."""
    if not _valid(obj):
        _check(obj)  # names the offending path
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False).encode("utf-8")


def sha256_hex(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


_MODE: list[int] = []


def file_mode() -> int:
    """``0o666`` less the process umask (read once): the mode ``open()`` would give a new file."""
    if not _MODE:
        umask = os.umask(0o022)
        os.umask(umask)
        _MODE.append(0o666 & ~umask)
    return _MODE[0]


def write_error(path: Path, e: OSError) -> StoreError:
    """A ``StoreError`` naming ``path`` and what the user can do about ``e``."""
    why = e.strerror or str(e)
    if e.errno in (errno.ENOSPC, errno.EDQUOT):
        hint = "the disk is full: free space and re-run (finished results are kept)"
    elif e.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        hint = "the store is not writable: a read-only store can only be re-run with every result cached"
    elif e.errno in (errno.ENOTDIR, errno.EEXIST):
        hint = "a file stands where the store needs a folder"
    else:
        hint = "the store cannot be written"
    return StoreError(f"{path}: {why} ({hint})")


def ensure_dir(path: Path) -> None:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise write_error(path, e) from None


Token = tuple[int, int, int]  # (inode, mtime_ns, size) of a file: changes whenever the file does


def token_of(st: os.stat_result) -> Token:
    return (st.st_ino, st.st_mtime_ns, st.st_size)


# The durable writes of the innermost ``deferred_sync`` scope, waiting for its end (None: outside one).
_DEFERRED: ContextVar[list[Path] | None] = ContextVar("egomine_deferred_sync", default=None)


@contextmanager
def deferred_sync(root: Path, on_failure: Callable[[list[Path]], None] | None = None) -> Iterator[None]:
    """Inside, a durable ``atomic_write`` skips its own fsync; on leaving, everything written inside
    is made durable at once: one ``syncfs`` of the filesystem holding ``root`` where the C library has
    it (Linux; it also makes the renames durable, which a file's fsync does not), else an fsync of each
    file. An item writes some 35 files; their fsyncs were about 6 % of its wall time on `wild` at
    2 workers. A power loss inside the scope loses what was written in it (an item recomputes); a
    killed process loses nothing (the page cache outlives it). Where making them durable fails (a
    full disk), ``on_failure`` gets the paths written before the ``StoreError`` is raised, to undo
    what must not read as done. Nested scopes sync at the outermost."""
    if _DEFERRED.get() is not None:
        yield
        return
    written: list[Path] = []
    scope = _DEFERRED.set(written)
    try:
        yield
    finally:
        _DEFERRED.reset(scope)
        if written:
            try:
                _make_durable(Path(root), written)
            except StoreError:
                if on_failure is not None:
                    on_failure(written)
                raise


@functools.cache
def _libc_syncfs() -> Callable[[int], int] | None:
    try:
        return ctypes.CDLL(None, use_errno=True).syncfs
    except (AttributeError, OSError):
        return None


def _syncfs(root: Path) -> bool:
    """``syncfs(2)`` of the filesystem holding ``root``; False where the C library has none or it fails."""
    syncfs = _libc_syncfs()
    if syncfs is None:
        return False
    try:
        fd = os.open(root, os.O_RDONLY)
    except OSError:
        return False
    try:
        return syncfs(fd) == 0
    finally:
        os.close(fd)


def _make_durable(root: Path, paths: list[Path]) -> None:
    if _syncfs(root):
        return
    for path in paths:
        try:
            fd = os.open(path, os.O_RDONLY)
        except FileNotFoundError:
            continue  # removed since (a file replaced inside the scope is listed again)
        except OSError as e:
            raise write_error(path, e) from None
        try:
            os.fsync(fd)
        except OSError as e:
            raise write_error(path, e) from None
        finally:
            os.close(fd)


def atomic_write(path: Path, data: bytes, *, durable: bool = True) -> Token:
    """Write ``data`` to ``path`` so that no reader ever sees a partial file; ``durable`` also
    fsyncs it (inside ``deferred_sync``: at the scope's end), so that it survives a power loss, not
    only a killed process. Returns the written
    file's token (the record index validates its rows by it). Failures raise ``StoreError``."""
    path = Path(path)
    ensure_dir(path.parent)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=TMP_PREFIX, dir=path.parent)
        with os.fdopen(fd, "wb") as fh:
            os.fchmod(fh.fileno(), file_mode())  # mkstemp creates 0600: a shared store must stay readable
            fh.write(data)
            fh.flush()
            if durable:
                pending = _DEFERRED.get()
                if pending is None:
                    os.fsync(fh.fileno())
                else:
                    pending.append(path)
            token = token_of(os.fstat(fh.fileno()))
        os.replace(tmp, path)
        return token
    except BaseException as e:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
        if isinstance(e, OSError) and not isinstance(e, StoreError):
            raise write_error(path, e) from None
        raise
