#!/bin/bash
# One shard of a `fulcrum sweep` per task of a Slurm job array. Copy this file, set the
# directives for your cluster, and submit it (or use submit-sweep.sh, which adds the merge):
#
#   sbatch --array=1-8 sweep.sbatch OUT SWEEP-ARGS...
#   e.g. sbatch --array=1-8 sweep.sbatch out/sweep scenes/circle.toml \
#            --set body_wall.lateral.stiffness=200,500,1000,2000 --seeds 10 --duration 6
#
# Task K of an N-task array runs the sweep's runs r with r mod N = K - 1 (`--shard slurm`
# reads K and N from SLURM_ARRAY_TASK_ID/_MIN/_COUNT) into OUT/<scene>-shard-K-of-N.csv; all
# shards share OUT. `--resume` makes a requeued or resubmitted task keep the runs it finished
# (a preempted or time-limited task loses at most the run it was in). Resubmit one failed
# shard alone with the same command and `--array=K`.
#
#SBATCH --job-name=fulcrum-sweep
#SBATCH --cpus-per-task=1
#SBATCH --time=01:00:00
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=fulcrum-sweep-%A_%a.out
# At the time limit Slurm sends SIGTERM: the sweep ends after the run in progress is dropped,
# its finished runs kept for --resume (exit 4). Ask for the signal early enough to finish:
#SBATCH --signal=B:TERM@60
set -euo pipefail

if [ $# -lt 2 ]; then
    echo "usage: sbatch --array=1-N $0 OUT SWEEP-ARGS..." >&2
    exit 2
fi
out=$1
shift
# The fulcrum binary: $FULCRUM, else the one on PATH.
fulcrum=${FULCRUM:-fulcrum}
exec "$fulcrum" sweep "$@" --shard slurm --resume --no-plots \
    --threads "${SLURM_CPUS_PER_TASK:-1}" --out "$out"
