"""The frames of a job: each frame's parts as they come in (or are found from an earlier run);
a frame is merged once, when all its parts are in, with `render merge`, then recorded in the
ledger, and only then are its parts deleted — so a driver that dies at any point leaves either
the parts or the recorded frame."""

import subprocess
import time

from . import plan


class Frames:
    """Collects each frame's parts and merges the frame when they are all in."""

    def __init__(self, args, parts_dir, ledger, identity, reused, log):
        self.args = args
        self.parts_dir = parts_dir
        self.ledger = ledger
        self.identity = identity
        self.arrived = {frame: list(names) for frame, names in reused.items()}
        self.log = log

    def merge_complete(self):
        """Merges every frame whose parts are all in already (all reused from a run before)."""
        for frame, names in self.arrived.items():
            if len(names) == self.args.shards:
                self.merge(frame)

    def add(self, frame, part_name):
        """Counts a part in; merges its frame when it was the last one."""
        self.arrived[frame].append(part_name)
        if len(self.arrived[frame]) == self.args.shards:
            self.merge(frame)

    def merge(self, frame):
        """`render merge` of the frame's parts into its output; records it, then deletes the parts."""
        args = self.args
        out = plan.frame_output(args.output, args.scene, frame, args.format)
        parts = [self.parts_dir / name for name in self.arrived[frame]]
        t = time.monotonic()
        cmd = [args.render, "merge", *map(str, parts), "-o", str(out), "--quiet"]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"frame {frame}: render merge failed: {done.stderr.strip()}")
        seconds = time.monotonic() - t
        self.ledger.record(out, self.identity.for_frame(frame), args.spp)
        if not args.keep_parts:
            for p in parts:
                p.unlink()
        self.log(f"frame {frame} merged -> {out} (merge {seconds:.2f} s)")
