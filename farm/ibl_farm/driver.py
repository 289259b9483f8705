"""The Ray side of the driver: what to ship, starting or joining Ray, and waiting for the tasks
(each part checked as it arrives, written once, its frame merged once all its parts are in)."""

import os
import shutil
from pathlib import Path

from . import atomic, partial


def shared_flags(args):
    """The flags every render of the job (tasks and the driver's probe) shares."""
    flags = []
    for name in ("width", "height", "seed"):
        value = getattr(args, name)
        if value is not None:
            flags += [f"--{name}", str(value)]
    return flags


def job_description(args, staging):
    """What every task needs: render and scene as the workers see them, and shared flags."""
    common = {"threads": args.threads, "flags": shared_flags(args)}
    if staging:
        return {"render": "./bin/render", "scene": f"scene/{Path(args.scene).name}", "shipped": True, **common}
    return {"render": str(Path(args.render).resolve()), "scene": str(Path(args.scene).resolve()),
            "shipped": False, **common}


def stage(args, into):
    """The working_dir to ship: bin/render and a copy of the scene's folder as scene/."""
    (into / "bin").mkdir()
    shutil.copy2(args.render, into / "bin" / "render")
    shutil.copytree(Path(args.scene).resolve().parent, into / "scene")
    return into


def start_ray(args, staging):
    """Joins the cluster at --address, or starts a local instance of --workers CPUs."""
    import ray

    import ibl_farm

    # The workers run this very package (the task's code), whatever ibl-farm a node may have
    # installed, and with --ship inside the uploaded render and scene.
    runtime_env = {"py_modules": [ibl_farm]}
    if staging:
        runtime_env["working_dir"] = str(staging)
    if args.address:
        ray.init(address=args.address, runtime_env=runtime_env, log_to_driver=True)
    else:
        # A new instance of our own: a bare ray.init() would join any cluster this machine
        # started last (/tmp/ray/ray_current_cluster), even a dead one. No dashboard.
        ray.init(address="local", num_cpus=args.workers, include_dashboard=False, runtime_env=runtime_env,
                 log_to_driver=True)
    return ray


def drive(args, ray, tracker, pending, parts_dir, frames, log):
    """Waits for the tasks, checks and writes each part once, has its frame merged once all
    its parts are in, and logs every attempt (a second attempt of a shard is Ray's retry after
    its worker died)."""
    attempts = {}
    total, done = len(pending), 0
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.2)
        try:
            events = ray.get(tracker.take.remote()) if tracker else []
        except ray.exceptions.RayError as e:
            log(f"warning: the log of attempts is lost ({e}); the tasks go on")
            tracker, events = None, []
        for frame, index, pid, where in events:
            n = attempts.get((frame, index), 0) + 1
            attempts[(frame, index)] = n
            if n == 1:
                log(f"frame {frame} shard {index}: running in worker pid {pid} on {where}")
            else:
                log(f"frame {frame} shard {index}: retry (attempt {n}) in worker pid {pid} on {where} "
                    f"after its worker died")
        for ref in ready:
            shard = pending.pop(ref)
            where, data = ray.get(ref)
            path = parts_dir / shard.part_name()
            # Checked under a name of its own before it takes the part's: a part of another
            # render never sits where a resume or a merge would take it for this one's.
            incoming = path.with_name(f".{path.name}.incoming")
            atomic.write(incoming, data)
            why = partial.problem(args.render, incoming, frames.identity.for_frame(shard.frame), shard.samples)
            if why:
                incoming.unlink(missing_ok=True)
                raise RuntimeError(
                    f"frame {shard.frame} shard {shard.index}: the part rendered on {where} is not of this "
                    f"render ({why}): that worker sees other scene files than the driver ({path})")
            os.replace(incoming, path)
            done += 1
            log(f"frame {shard.frame} shard {shard.index} (samples {shard.samples.start}..{shard.samples.stop}) "
                f"in: {done}/{total} tasks")
            frames.add(shard.frame, shard.part_name())
