"""`ibl-farm SCENE --frames A..B --spp N --shards K [--address ADDR] -o OUT_DIR`: renders the
frames as frame x sample-range tasks on Ray and merges each frame as soon as its parts are in."""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from . import driver, partial, plan, resume
from .frames import Frames
from .ledger import Ledger

# Ray reads this when it starts (before `import ray` in this process, and in every process
# of a local instance, which inherits it): no usage statistics are collected or sent.
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")


def parse_args(argv):
    p = argparse.ArgumentParser(prog="ibl-farm", description=__doc__)
    p.add_argument("scene", help="the .toml scene file (an [animation] for frames other than 0)")
    p.add_argument("--frames", required=True, type=plan.parse_range, metavar="A..B",
                   help="frames A (inclusive) to B (exclusive)")
    p.add_argument("--spp", required=True, type=int, help="camera samples per pixel of each frame")
    p.add_argument("--shards", required=True, type=int, help="sample-range tasks per frame")
    p.add_argument("--address", help="a running Ray cluster (ray.init's address); none: a local Ray instance")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="OUT_DIR",
                   help="folder of the frames, SCENE-STEM_####.EXT")
    p.add_argument("--format", default="exr", choices=["exr", "png", "hdr", "pfm"], help="frame format")
    p.add_argument("--render", default=os.environ.get("IBL_RENDER") or shutil.which("render"),
                   help="the render binary (default: $IBL_RENDER, else `render` on PATH)")
    p.add_argument("--ship", action="store_true",
                   help="upload the render binary and the scene's folder to the workers (Ray runtime_env "
                        "working_dir) instead of running them from paths every worker sees")
    p.add_argument("--workers", type=int,
                   help="CPUs of the local Ray instance (default: all cores); ignored with --address")
    p.add_argument("--threads", type=int, default=1, help="threads (and Ray CPUs) per task")
    p.add_argument("--width", type=int, help="override the scene's width")
    p.add_argument("--height", type=int, help="override the scene's height")
    p.add_argument("--seed", type=int, help="override the scene's seed")
    p.add_argument("--keep-parts", action="store_true", help="keep each frame's partials after its merge")
    args = p.parse_args(argv)
    if not args.render:
        p.error("no render binary: give --render PATH or set IBL_RENDER")
    try:
        plan.sample_ranges(args.spp, args.shards)
    except ValueError as e:
        p.error(str(e))
    if args.threads < 1:
        p.error("--threads must be at least 1")
    return args


def log(msg):
    print(f"ibl-farm: {msg}", flush=True)


def probe_identity(args, parts_dir):
    """Renders one sample of one pixel of the last frame asked, with the tasks' flags: this
    refuses a frame range the scene lacks before any task starts, and its partial's header is
    the identity (scene digest, seed, resolution) every part of the job must have."""
    probe = parts_dir / f".probe-{os.getpid()}.ckpt"
    cmd = [args.render, args.scene, "--frame", str(args.frames.stop - 1), "--samples", "0..1",
           "--crop", "0,0,1,1", "--threads", "1", "--quiet", *driver.shared_flags(args), "-o", str(probe)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    try:
        if done.returncode != 0:
            raise RuntimeError(done.stderr.strip())
        return partial.read_header(args.render, probe).identity
    finally:
        probe.unlink(missing_ok=True)


def run(args):
    started = time.monotonic()
    args.output.mkdir(parents=True, exist_ok=True)
    parts_dir = args.output / "parts"
    parts_dir.mkdir(exist_ok=True)
    identity = probe_identity(args, parts_dir)
    ledger = Ledger(args.output)
    left = resume.what_is_left(args, identity, parts_dir, ledger, log)
    frames = Frames(args, parts_dir, ledger, identity, left.reused, log)
    frames.merge_complete()
    # Set-up (the probe, the resume scan, merges of frames already complete) is counted with
    # Ray's start: with no tasks left it is all the run did.
    ray_started = time.monotonic()
    if left.tasks:
        with tempfile.TemporaryDirectory(prefix="ibl-farm-ship-") as tmp:
            staging = driver.stage(args, Path(tmp)) if args.ship else None
            ray = driver.start_ray(args, staging)
            ray_started = time.monotonic()
            from .tasks import render_shard, start_tracker

            job = driver.job_description(args, staging)
            tracker = start_tracker()
            pending = {render_shard.options(num_cpus=args.threads).remote(job, s, tracker): s for s in left.tasks}
            log(f"{len(left.tasks)} tasks: frames {args.frames.start}..{args.frames.stop} x {args.shards} shards "
                f"of {args.spp} spp on {int(ray.cluster_resources().get('CPU', 0))} CPUs"
                + (" (shipped: render and the scene's folder in the runtime environment)" if staging else ""))
            driver.drive(args, ray, tracker, pending, parts_dir, frames, log)
            finished = time.monotonic()
            ray.shutdown()
    else:
        finished = time.monotonic()
        log("no tasks left to run")
    log(f"done: {len(args.frames)} frames in {finished - started:.2f} s (set-up and Ray start {ray_started - started:.2f} s, "
        f"tasks and merges {finished - ray_started:.2f} s) -> {args.output}")


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        run(args)
    except Exception as e:  # one clear line, as render's errors
        print(f"ibl-farm: error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
