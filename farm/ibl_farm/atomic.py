"""Atomic file writes: a temporary file beside the target, flushed to disk, then renamed over
it, so that a driver killed at any moment leaves the old file or the new one, never half."""

import os
from pathlib import Path


def write(path, data):
    """Writes `data` (bytes) to `path` atomically."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
