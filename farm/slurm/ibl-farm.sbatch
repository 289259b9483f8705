#!/bin/bash
# ibl-farm under Slurm, Ray's own pattern (docs/farm.md, "Slurm"): one job; the first node of
# the allocation runs the Ray head, every other node a Ray worker node, each as a job step
# (`srun … ray start … --block`); the driver runs in the batch step on the first node; the
# job's end stops the whole cluster. Submit from the repository (or edit the paths):
#
#   sbatch --nodes=2 farm/slurm/ibl-farm.sbatch scenes/turntable.toml --frames 0..24 --spp 256 --shards 8 -o out
#
# Every node must see the render binary ($IBL_RENDER), the scene and OUT_DIR's parent at the
# same paths (a shared file system), or add --ship to the arguments.
#SBATCH --job-name=ibl-farm
#SBATCH --ntasks-per-node=1
#SBATCH --exclusive
#SBATCH --output=ibl-farm-%j.log
set -euo pipefail

: "${IBL_FARM_VENV:=$PWD/target/farm-venv}"  # a venv with `pip install ./farm`
: "${IBL_RENDER:=$PWD/target/release/render}"
export IBL_RENDER RAY_USAGE_STATS_ENABLED=0
ray=("$IBL_FARM_VENV/bin/python" -m ray.scripts.scripts)
port=${IBL_FARM_RAY_PORT:-6379}
# The CPUs Slurm gives this job on each node (the whole node with --exclusive).
cpus=${SLURM_CPUS_ON_NODE:?not inside a Slurm job}

mapfile -t nodes < <(scontrol show hostnames "$SLURM_JOB_NODELIST")
head_node=${nodes[0]}
# The head's first address that is not loopback (`hostname --ip-address`, as in Ray's own
# example, gives 127.0.x.1 where /etc/hosts maps the host name there: no other node can reach it).
head_ip=$(srun --nodes=1 --ntasks=1 -w "$head_node" hostname -I | awk '{print $1}')
echo "ibl-farm.sbatch: Ray head on $head_node ($head_ip:$port), ${#nodes[@]} node(s), $cpus CPUs each"

srun --nodes=1 --ntasks=1 -w "$head_node" --overlap \
    "${ray[@]}" start --head --node-ip-address="$head_ip" --port="$port" \
    --num-cpus="$cpus" --include-dashboard=false --disable-usage-stats --block &
# Wait for the head to answer before the workers join and the driver connects.
for _ in $(seq 60); do
    "${ray[@]}" status --address "$head_ip:$port" >/dev/null 2>&1 && break
    sleep 2
done
for node in "${nodes[@]:1}"; do
    srun --nodes=1 --ntasks=1 -w "$node" --overlap \
        "${ray[@]}" start --address "$head_ip:$port" --num-cpus="$cpus" --block &
done
# Every node in before the driver starts: tasks queued while a node is still joining may all
# run on the nodes already there.
"$IBL_FARM_VENV/bin/python" - "$head_ip:$port" "${#nodes[@]}" <<'EOF'
import sys, time, ray
ray.init(address=sys.argv[1], logging_level="ERROR")
want = int(sys.argv[2])
for _ in range(90):
    alive = sum(n["Alive"] for n in ray.nodes())
    if alive >= want:
        sys.exit(0)
    time.sleep(2)
sys.exit(f"ibl-farm.sbatch: only {alive} of {want} Ray nodes joined in 3 minutes")
EOF

"$IBL_FARM_VENV/bin/python" -m ibl_farm.cli "$@" --address "$head_ip:$port"
