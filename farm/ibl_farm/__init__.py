"""ibl-farm: render an ibl scene's frames as sample-range shards on Ray, merged exactly.

Each Ray task renders one frame x one sample range with the `render` binary into an exact
partial (`render --samples A..B -o PART.ckpt`); the driver merges a frame with `render merge`
as soon as all its parts are in. The sums are exact integers, so a frame is bit-identical to
a single `render --spp N` whatever the shards, the workers and the retries (docs/farm.md).
"""

__version__ = "0.1.0"
