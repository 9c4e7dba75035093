#!/bin/bash
# One shard of a `fulcrum sweep` per task of a Slurm job array. Copy this file, set the
# directives for your cluster, and submit it (or use submit-sweep.sh, which adds the merge):
#
#   sbatch --array=1-N sweep.sbatch OUT N SWEEP-ARGS...
#   e.g. sbatch --array=1-8 sweep.sbatch $PWD/out/sweep 8 $PWD/scenes/circle.toml \
#            --set body_wall.lateral.stiffness=200,500,1000,2000 --seeds 10 --duration 6
#
# Array task K is shard K of N: the sweep's runs r with r mod N = K - 1, into
# OUT/<scene>-shard-K-of-N.csv; all shards share OUT. N is given, not read from the array, so a
# failed shard is resubmitted alone with the same command and `--array=K`. `--resume` makes a
# requeued or resubmitted task keep the runs it finished (a preempted or time-limited task loses
# at most the run it was in).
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

if [ $# -lt 3 ]; then
    echo "usage: sbatch --array=1-N $0 OUT N SWEEP-ARGS..." >&2
    exit 2
fi
out=$1
count=$2
shift 2
# The shard's flags are this script's: the same flag in the arguments would make every task fail.
for a in "$@"; do
    case $a in
    --shard | --shard=* | --out | --out=* | --resume | --overwrite | --no-plots | --threads | --threads=* | --junit | --junit=*)
        echo "argument $a: this script sets --shard, --out, --resume, --no-plots, --threads and --junit itself" >&2
        exit 2
        ;;
    esac
done
# The fulcrum binary: $FULCRUM, else the one on PATH.
fulcrum=${FULCRUM:-fulcrum}
exec "$fulcrum" sweep "$@" --shard "${SLURM_ARRAY_TASK_ID:?not in a job array}/$count" --resume --no-plots \
    --threads "${SLURM_CPUS_PER_TASK:-1}" --out "$out"
