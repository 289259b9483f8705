"""What to render: the frames, each frame's sample ranges, and the names of the outputs."""

from dataclasses import dataclass
from pathlib import Path


def parse_range(text):
    """`A..B` (B exclusive, A < B) as a range; ValueError naming the text otherwise."""
    a, sep, b = text.partition("..")
    try:
        start, end = int(a), int(b)
    except ValueError:
        start, end = -1, -1
    if not sep or start < 0 or start >= end:
        raise ValueError(f"`{text}` is not a range A..B of whole numbers with A < B (B exclusive)")
    return range(start, end)


def sample_ranges(spp, shards):
    """`shards` contiguous ranges tiling samples 0..spp, sizes differing by at most one."""
    if shards < 1 or shards > spp:
        raise ValueError(f"--shards {shards} must lie in 1..={spp} (each shard holds at least one sample)")
    return [range(i * spp // shards, (i + 1) * spp // shards) for i in range(shards)]


@dataclass(frozen=True)
class Shard:
    """One Ray task: samples `samples` of every pixel of frame `frame`."""

    frame: int
    index: int
    samples: range

    def part_name(self):
        """The partial's file name, unique per frame and shard."""
        return f"frame{self.frame:04d}_shard{self.index:03d}_{self.samples.start}-{self.samples.stop}.ckpt"


def frame_shards(frame, spp, count):
    """The tasks of one frame: its `count` sample ranges."""
    return [Shard(frame, i, r) for i, r in enumerate(sample_ranges(spp, count))]


def frame_output(out_dir, scene, frame, ext):
    """`OUT_DIR/<scene stem>_####.EXT`, as `render --frames` names frames."""
    return Path(out_dir) / f"{Path(scene).stem}_{frame:04d}.{ext}"
