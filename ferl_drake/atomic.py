"""Atomic, durable file writes: the one way this project writes a file a kill must not tear."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path


def fsync_dir(path: str | Path) -> None:
    """Makes a rename or a new entry in ``path`` durable (POSIX; a no-op where unsupported)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | Path, mode: int = 0o644):
    """Yields a temporary path beside ``path``; on success it is fsynced and renamed over
    ``path`` (readers see the old file or the new one, never a part), on error removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, mode)  # mkstemp makes it private
        os.replace(tmp, path)
        fsync_dir(path.parent)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def sha256_file(path: str | Path) -> str:
    """The SHA-256 of a file, read in 1 MB blocks (checkpoints, the policy manifest)."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def clean_temporaries(folder: str | Path) -> list[Path]:
    """Removes the ``.NAME.*.tmp`` files a killed ``atomic_path`` left in `folder` (a kill
    between mkstemp and the rename); only this writer's own pattern, never a symlink's target.
    Call it where one writer owns the folder (under the run lock)."""
    folder = Path(folder)
    stale = [p for p in folder.glob(".*.tmp") if p.is_file() or p.is_symlink()] \
        if folder.is_dir() else []
    for p in stale:
        p.unlink(missing_ok=True)
    return stale


def write_bytes(path: str | Path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text(path: str | Path, text: str) -> None:
    write_bytes(path, text.encode())


def write_json(path: str | Path, data) -> None:
    write_text(path, json.dumps(data, indent=2) + "\n")
