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

from . import plan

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


def job_description(args, staging):
    """What every task needs: render and scene as the workers see them, and shared flags."""
    flags = []
    for name in ("width", "height", "seed"):
        value = getattr(args, name)
        if value is not None:
            flags += [f"--{name}", str(value)]
    if staging:
        return {"render": "./bin/render", "scene": f"scene/{Path(args.scene).name}",
                "shipped": True, "threads": args.threads, "flags": flags}
    return {"render": str(Path(args.render).resolve()), "scene": str(Path(args.scene).resolve()),
            "shipped": False, "threads": args.threads, "flags": flags}


def stage(args, into):
    """The working_dir to ship: bin/render and a copy of the scene's folder as scene/."""
    (into / "bin").mkdir()
    shutil.copy2(args.render, into / "bin" / "render")
    shutil.copytree(Path(args.scene).resolve().parent, into / "scene")
    return into


def start_ray(args, staging):
    import ray

    runtime_env = {"working_dir": str(staging)} if staging else None
    if args.address:
        ray.init(address=args.address, runtime_env=runtime_env, log_to_driver=True)
    else:
        # One machine, loopback only, no dashboard.
        ray.init(num_cpus=args.workers, include_dashboard=False, _node_ip_address="127.0.0.1",
                 runtime_env=runtime_env, log_to_driver=True)
    return ray


def merge_frame(args, frame, parts_dir, parts):
    """`render merge` of a frame's parts into its output; returns the merge's seconds."""
    out = plan.frame_output(args.output, args.scene, frame, args.format)
    t = time.monotonic()
    cmd = [args.render, "merge", *[str(parts_dir / p) for p in parts], "-o", str(out), "--quiet"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"frame {frame}: render merge failed: {done.stderr.strip()}")
    if not args.keep_parts:
        for p in parts:
            (parts_dir / p).unlink()
    return out, time.monotonic() - t


def write_part(path, data):
    """Writes a partial atomically (a temporary file beside it, then rename)."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def run(args):
    started = time.monotonic()
    args.output.mkdir(parents=True, exist_ok=True)
    parts_dir = args.output / "parts"
    parts_dir.mkdir(exist_ok=True)
    # Refuse a frame range the scene does not have before any task starts.
    check = subprocess.run([args.render, args.scene, "--frame", str(args.frames.stop - 1), "--spp", "1",
                            "--width", "1", "--height", "1", "--quiet", "-o", str(parts_dir / "check.ckpt")],
                           capture_output=True, text=True)
    if check.returncode != 0:
        raise RuntimeError(check.stderr.strip())
    (parts_dir / "check.ckpt").unlink()
    with tempfile.TemporaryDirectory(prefix="ibl-farm-ship-") as tmp:
        staging = stage(args, Path(tmp)) if args.ship else None
        ray = start_ray(args, staging)
        ray_started = time.monotonic()
        from .tasks import Tracker, render_shard

        job = job_description(args, staging)
        tracker = Tracker.remote()
        todo = plan.shards(args.frames, args.spp, args.shards)
        pending = {render_shard.options(num_cpus=args.threads).remote(job, s, tracker): s for s in todo}
        log(f"{len(todo)} tasks: frames {args.frames.start}..{args.frames.stop} x {args.shards} shards "
            f"of {args.spp} spp on {int(ray.cluster_resources().get('CPU', 0))} CPUs")
        drive(args, ray, tracker, pending, parts_dir, len(todo))
        finished = time.monotonic()
    log(f"done: {len(args.frames)} frames in {finished - started:.2f} s (Ray start {ray_started - started:.2f} s, "
        f"tasks and merges {finished - ray_started:.2f} s) -> {args.output}")


def drive(args, ray, tracker, pending, parts_dir, total):
    """Waits for the tasks, writes each part once, merges each frame once all its parts are
    in, and logs every attempt (a second attempt of a shard is Ray's retry after its worker
    died)."""
    attempts = {}
    arrived = {f: [] for f in args.frames}
    done = 0
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.2)
        for frame, index, pid, host in ray.get(tracker.take.remote()):
            n = attempts.get((frame, index), 0) + 1
            attempts[(frame, index)] = n
            if n == 1:
                log(f"frame {frame} shard {index}: running in worker pid {pid} on {host}")
            else:
                log(f"frame {frame} shard {index}: retry (attempt {n}) in worker pid {pid} on {host} "
                    f"after its worker died")
        for ref in ready:
            shard = pending.pop(ref)
            data = ray.get(ref)
            write_part(parts_dir / shard.part_name(), data)
            done += 1
            arrived[shard.frame].append(shard.part_name())
            log(f"frame {shard.frame} shard {shard.index} (samples {shard.samples.start}..{shard.samples.stop}) "
                f"in: {done}/{total} tasks")
            if len(arrived[shard.frame]) == args.shards:
                out, seconds = merge_frame(args, shard.frame, parts_dir, arrived[shard.frame])
                log(f"frame {shard.frame} merged -> {out} (merge {seconds:.2f} s)")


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
