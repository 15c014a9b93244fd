"""Atomic checkpoints: write to a temporary file, fsync, then rename over the old one.

A crash at any point leaves either the previous checkpoint or the new one, never a torn file. Each
checkpoint carries ``meta`` (recipe, env, ...); loading refuses a file whose meta does not match.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import torch


class CheckpointError(RuntimeError):
    """A checkpoint that is missing, corrupt, or from another recipe or environment."""


def save_checkpoint(path: str | Path, state: dict, meta: dict) -> Path:
    """Saves ``{"meta": meta, "state": state}`` to ``path`` atomically; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save({"meta": meta, "state": state}, f)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes files private (0600); use the usual permissions
        os.replace(tmp, path)  # atomic on POSIX: readers see the old file or the new one
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)  # make the rename itself durable
        finally:
            os.close(dir_fd)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_checkpoint(path: str | Path, expect: dict | None = None) -> dict:
    """Loads the state saved by :func:`save_checkpoint`; every key of ``expect`` must match its meta."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # truncated zip, garbage bytes, unpickling errors
        raise CheckpointError(f"checkpoint {path} is corrupt or unreadable ({type(e).__name__})") from None
    if not isinstance(blob, dict) or "meta" not in blob or "state" not in blob:
        raise CheckpointError(f"{path} is not a checkpoint written by this project")
    for key, want in (expect or {}).items():
        got = blob["meta"].get(key)
        if got != want:
            raise CheckpointError(f"checkpoint {path} has {key}={got!r}, this run needs {key}={want!r}")
    return blob["state"]
