"""The Ray side: the shard task (one `render --samples` run) and the tracker that tells the
driver where each attempt runs, so that a retry after a dead worker shows in the log."""

import ctypes
import os
import signal
import socket
import subprocess
import tempfile

import ray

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

    def started(self, frame, shard, pid, host):
        self.events.append((frame, shard, pid, host))

    def take(self):
        events, self.events = self.events, []
        return events


@ray.remote(max_retries=MAX_RETRIES)
def render_shard(job, shard, tracker):
    """Renders `shard` (frame x sample range) with the job's `render` into a partial and
    returns (this worker's host name, the partial's bytes): the driver writes it (workers need
    no shared output folder) and names the host if the part is not of the driver's render.

    `job` holds the render binary and scene paths as the worker sees them (absolute on a
    shared path, relative to the runtime environment's working_dir when shipped), and the
    flags every shard of the job shares.
    """
    ray.get(tracker.started.remote(shard.frame, shard.index, os.getpid(), socket.gethostname()))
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
            return socket.gethostname(), f.read()
