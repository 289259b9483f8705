"""The record of the frames a farm has merged into OUT_DIR (`OUT_DIR/ibl-farm.json`): for
each frame file, the render it is of (scene digest, seed, resolution, frame, passes) and its spp. A
rerun after the driver died skips exactly the frames recorded for the same render; a frame
file without a record (or with another render's) is rendered again."""

import json
from pathlib import Path

from . import atomic

NAME = "ibl-farm.json"


def _entry(identity, spp):
    return {"digest": identity.digest.hex(), "seed": identity.seed, "width": identity.width,
            "height": identity.height, "frame": identity.frame, "passes": identity.passes,
            "spp": spp}


class Ledger:
    """The frames merged into one OUT_DIR, written atomically after every merge."""

    def __init__(self, out_dir):
        self.path = Path(out_dir) / NAME
        self.frames = {}
        if self.path.exists():
            try:
                data = json.loads(self.path.read_text())
                self.frames = dict(data["frames"])
            except (OSError, ValueError, KeyError, TypeError) as e:
                raise RuntimeError(f"{self.path}: unreadable record of merged frames ({e}); "
                                   f"move it away to render every frame again") from None

    def has(self, output, identity, spp):
        """Whether `output` (a frame file) exists and is recorded as this render at `spp`."""
        return Path(output).is_file() and self.frames.get(Path(output).name) == _entry(identity, spp)

    def record(self, output, identity, spp):
        """Records `output` as merged (after its file was written, atomically)."""
        self.frames[Path(output).name] = _entry(identity, spp)
        atomic.write(self.path, json.dumps({"version": 1, "frames": self.frames}, indent=1).encode())

