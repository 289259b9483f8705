"""The header of a partial (`render --samples A..B -o PART.ckpt`, checkpoint format 4,
docs/checkpoint.md): whose render it is and which samples and pixels it holds, read by the
job's own `render info --json` (without the sums), so that the driver can tell a part of this
job from a foreign or damaged one without a copy of the binary layout."""

import json
import subprocess
from dataclasses import dataclass

# The checkpoint format this farm's parts are checked against (`render info` reads them; a
# part of another format is refused by it, naming both).
VERSION = 4


@dataclass(frozen=True)
class Identity:
    """What a part belongs to, as `render merge` compares parts: the scene digest (its files'
    bytes and the image-changing options), seed, resolution and frame (None: a still scene)."""

    digest: bytes
    seed: int
    width: int
    height: int
    frame: object
    passes: int = 0

    def differs(self, other):
        """What differs from `other`, in words; None when nothing does."""
        if (self.width, self.height) != (other.width, other.height):
            return f"it is {self.width}x{self.height}, this job {other.width}x{other.height}"
        if self.seed != other.seed:
            return f"seed {self.seed}, this job's is {other.seed}"
        if self.frame != other.frame:
            return f"it is of {frame_name(self.frame)}, expected {frame_name(other.frame)}"
        if self.passes != other.passes:
            return f"it holds passes {self.passes:#x}, this job {other.passes:#x}"
        if self.digest != other.digest:
            return "another scene digest (other scene files, or other image options)"
        return None

    def for_frame(self, frame):
        """The identity of `frame` of the same render (frames differ only in the frame)."""
        return Identity(self.digest, self.seed, self.width, self.height,
                        None if self.frame is None else frame, self.passes)


def frame_name(frame):
    """'frame K' or 'a still scene'."""
    return "a still scene" if frame is None else f"frame {frame}"


@dataclass(frozen=True)
class Header:
    """A partial's identity, crop (x0, y0, x1, y1) and sample range."""

    identity: Identity
    crop: tuple
    samples: range


def read_header(render, path):
    """The header of the partial at `path` as `render info --json` reads it (the binary that
    writes the parts knows their layout; this module does not), its length checked against
    it; ValueError naming the file otherwise. (The sums' checksum is checked by `render
    merge`.)"""
    try:
        done = subprocess.run([str(render), "info", "--json", str(path)], capture_output=True, text=True)
    except OSError as e:
        raise ValueError(f"{path}: cannot run {render} info: {e.strerror}") from None
    if done.returncode != 0:
        raise ValueError(done.stderr.strip().removeprefix("render info: error: ") or
                         f"{path}: {render} info exited with {done.returncode}")
    try:
        h = json.loads(done.stdout)
        if h["format"] != VERSION:
            raise ValueError(f"{path}: checkpoint format {h['format']}, this farm reads format {VERSION}")
        identity = Identity(bytes.fromhex(h["digest"]), h["seed"], h["width"], h["height"],
                            h["frame"], h["passes"])
        (x0, y0, x1, y1), (first, end) = h["crop"], h["samples"]
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{path}: {render} info printed what this farm cannot read ({e})") from None
    return Header(identity, (x0, y0, x1, y1), range(first, end))


def problem(render, path, want, samples):
    """Why the file at `path` is not the whole-frame part of samples `samples` of the render
    `want`, in words (as `render` reads it); None when it is."""
    try:
        h = read_header(render, path)
    except ValueError as e:
        return str(e)
    why = h.identity.differs(want)
    if why:
        return why
    if h.crop != (0, 0, want.width, want.height):
        return f"it is of crop {h.crop}, not the whole frame"
    if h.samples != samples:
        return (f"it holds samples {h.samples.start}..{h.samples.stop}, "
                f"not {samples.start}..{samples.stop}")
    return None
