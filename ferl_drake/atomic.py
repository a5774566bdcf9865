"""Atomic, durable file writes: the one way this project writes a file a kill must not tear."""

from __future__ import annotations

import contextlib
import json
import math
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


def _finite(value):
    """``value`` with every number a plain finite one or None (numpy scalars and arrays
    unwrapped): what strict JSON can hold."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        return _finite(value.tolist())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    return value


def strict_json(data, indent: int | None = 2) -> str:
    """JSON that every reader parses (RFC 8259 has no NaN or Infinity, which Python's
    ``json`` writes and JavaScript's ``JSON.parse`` or jq refuse): a number that is not finite
    (the interval of a mean over one episode, the period of a gait without one) is written
    ``null``. The form of every JSON file a user gets from ``ferl``."""
    return json.dumps(_finite(data), indent=indent, allow_nan=False)


def write_json(path: str | Path, data, strict: bool = False) -> None:
    """Writes ``data`` atomically as JSON.

    :param strict: :func:`strict_json` (non-finite numbers as null), for a file a user is
        handed (``ferl evaluate --json``, ``ferl analyze``'s figures). Without it a NaN stays
        Python's ``NaN``, as in the caches and checkpoints this project reads back itself,
        whose readers and hashes expect the float.
    """
    write_text(path, (strict_json(data) if strict else json.dumps(data, indent=2)) + "\n")
