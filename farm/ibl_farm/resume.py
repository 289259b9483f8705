"""What is left of a job in OUT_DIR after an earlier run (one whose driver died, or was
stopped): frames recorded as merged for the same render are skipped, parts of this render
already in OUT_DIR/parts/ are reused, everything else becomes a task again."""

from dataclasses import dataclass, field

from . import partial, plan


@dataclass
class Left:
    """The work a run still has: tasks to run, and the parts reused for each frame."""

    tasks: list = field(default_factory=list)
    reused: dict = field(default_factory=dict)


def what_is_left(args, identity, parts_dir, ledger, log):
    """Splits the job into frames already merged, parts already rendered (their headers
    checked against `identity`: scene digest, seed, resolution, frame, samples, whole frame)
    and the tasks still to run; logs each decision."""
    left = Left()
    # A part the last driver received but had not checked yet (it died in between): it is
    # not known to be this render's, and its task runs again.
    for stale in sorted(parts_dir.glob(".*.incoming")):
        log(f"removing {stale}: received by an earlier run, never checked")
        stale.unlink(missing_ok=True)
    for frame in args.frames:
        want = identity.for_frame(frame)
        out = plan.frame_output(args.output, args.scene, frame, args.format)
        if ledger.has(out, want, args.spp):
            log(f"frame {frame}: already merged -> {out}, skipped")
            continue
        if out.exists():
            log(f"frame {frame}: {out} has no record of this render in {ledger.path.name}: rendering it again")
        left.reused[frame] = []
        for shard in plan.frame_shards(frame, args.spp, args.shards):
            path = parts_dir / shard.part_name()
            if not path.exists():
                left.tasks.append(shard)
                continue
            why = partial.problem(args.render, path, want, shard.samples)
            if why is None:
                log(f"frame {frame} shard {shard.index}: reusing {path}")
                left.reused[frame].append(shard.part_name())
            else:
                log(f"frame {frame} shard {shard.index}: {path} is not a part of this render ({why}): "
                    f"rendering it again")
                left.tasks.append(shard)
    return left
