"""The header of a partial (`render --samples A..B -o PART.ckpt`, checkpoint format 4,
docs/checkpoint.md): whose render it is and which samples and pixels it holds, read without
its sums, so that the driver can tell a part of this job from a foreign or damaged one."""

import struct
from dataclasses import dataclass
from pathlib import Path

MAGIC = b"IBLCKPT\0"
VERSION = 4
# Magic, version, width, height, spp, seed, digest (32), first sample, crop (x0, y0, x1, y1),
# animated flag, frame, passes (bit mask), cut-out flags.
_HEADER = struct.Struct("<8sIIIIQ32sIIIIIIIII")
# Per pixel: R, G, B sums (i128 each), hits (u32), catcher samples (u32), the catchers' lit
# and unshadowed sums (i128 each), then 16 bytes per summed pass channel; at the end BLAKE3
# of everything before.
RECORD_LEN = 3 * 16 + 4 + 4 + 2 * 16
PASS_CHANNEL_LEN = 16
# Summed channels of each pass, by bit: albedo, normal, depth, position, shadow (none of its
# own: the ratio of the catcher sums), diffuse, specular.
_PASS_CHANNELS = (3, 3, 1, 3, 0, 3, 3)
CHECKSUM_LEN = 32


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


def read_header(path):
    """The header of the partial at `path`, its length checked against it; ValueError naming
    the file otherwise. (The sums' checksum is checked by `render merge`.)"""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            head = f.read(_HEADER.size)
        length = path.stat().st_size
    except OSError as e:
        raise ValueError(f"{path}: cannot read it: {e.strerror}") from None
    if len(head) < _HEADER.size:
        raise ValueError(f"{path}: truncated ({len(head)} bytes), not a partial")
    (magic, version, width, height, spp, seed, digest, first,
     x0, y0, x1, y1, animated, frame, passes, cutout) = _HEADER.unpack(head)
    if magic != MAGIC:
        raise ValueError(f"{path}: not an ibl checkpoint")
    if version != VERSION:
        raise ValueError(f"{path}: checkpoint format {version}, this farm reads format {VERSION} "
                         "(a render binary of another version wrote it)")
    if (not (x0 < x1 <= width and y0 < y1 <= height) or animated not in (0, 1)
            or passes >> len(_PASS_CHANNELS) or cutout not in (0, 1, 3)):
        raise ValueError(f"{path}: damaged header")
    channels = sum(c for bit, c in enumerate(_PASS_CHANNELS) if passes >> bit & 1)
    record = RECORD_LEN + PASS_CHANNEL_LEN * channels
    expected = _HEADER.size + (x1 - x0) * (y1 - y0) * record + CHECKSUM_LEN
    if length != expected:
        raise ValueError(f"{path}: {length} bytes, a partial of its header has {expected} (truncated or damaged)")
    identity = Identity(digest, seed, width, height, frame if animated else None, passes)
    return Header(identity, (x0, y0, x1, y1), range(first, first + spp))


def problem(path, want, samples):
    """Why the file at `path` is not the whole-frame part of samples `samples` of the render
    `want`, in words; None when it is."""
    try:
        h = read_header(path)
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
