"""The Ray side: the shard task (one `render --samples` run) and the tracker that tells the
driver where each attempt runs, so that a retry after a dead worker shows in the log."""

import ctypes
import os
import signal
import socket
import subprocess
import tempfile

import ray
from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

# Ray retries a task whose worker process dies (system failures) this many times; a render
# that fails by itself (a bad scene, a full disk) is not retried: it would fail again.
MAX_RETRIES = 3


def _die_with_parent():
    """Runs in the `render` child before exec: if the worker dies (killed, node lost), the
    kernel kills the render too, so no orphan keeps a core busy after Ray's retry."""
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        pr_set_pdeathsig = 1
        libc.prctl(pr_set_pdeathsig, signal.SIGKILL)
    except OSError:
        pass  # not Linux: the orphan finishes its shard and exits


@ray.remote(num_cpus=0)
class Tracker:
    """Collects 'attempt started' events from the tasks; the driver drains them."""

    def __init__(self):
        self.events = []

    def started(self, frame, shard, pid, where):
        self.events.append((frame, shard, pid, where))

    def take(self):
        events, self.events = self.events, []
        return events


def start_tracker():
    """A Tracker on the driver's own node: placed elsewhere, losing that node would take the
    job's log of attempts with it (and the driver cannot outlive its own node anyway)."""
    here = ray.get_runtime_context().get_node_id()
    return Tracker.options(scheduling_strategy=NodeAffinitySchedulingStrategy(here, soft=False)).remote()


@ray.remote(max_retries=MAX_RETRIES)
def render_shard(job, shard, tracker):
    """Renders `shard` (frame x sample range) with the job's `render` into a partial and
    returns (where it ran: host and Ray node, the partial's bytes): the driver writes it
    (workers need no shared output folder) and names the node if the part is not of its render.

    `job` holds the render binary and scene paths as the worker sees them (absolute on a
    shared path, relative to the runtime environment's working_dir when shipped), and the
    flags every shard of the job shares.
    """
    # Host and Ray node: several nodes may share a host (and a host name).
    where = f"{socket.gethostname()} (node {ray.get_runtime_context().get_node_id()[:8]})"
    try:
        ray.get(tracker.started.remote(shard.frame, shard.index, os.getpid(), where))
    except ray.exceptions.RayError:
        pass  # the log of attempts is lost, not the shard
    render = job["render"]
    if job["shipped"] and not os.access(render, os.X_OK):
        os.chmod(render, 0o755)  # an uploaded working_dir may drop the executable bit
    with tempfile.TemporaryDirectory(prefix="ibl-farm-") as tmp:
        part = os.path.join(tmp, shard.part_name())
        cmd = [
            render,
            job["scene"],
            "--frame",
            str(shard.frame),
            "--samples",
            f"{shard.samples.start}..{shard.samples.stop}",
            "--threads",
            str(job["threads"]),
            "-o",
            part,
            "--quiet",
            *job["flags"],
        ]
        done = subprocess.run(cmd, capture_output=True, text=True, preexec_fn=_die_with_parent)
        if done.returncode != 0:
            raise RuntimeError(
                f"frame {shard.frame} shard {shard.index}: `{' '.join(cmd)}` failed "
                f"(exit {done.returncode}): {done.stderr.strip()}"
            )
        with open(part, "rb") as f:
            return where, f.read()
