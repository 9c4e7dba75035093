#!/bin/bash
# One shard of `fulcrum test` (the scenes' expectations) per task of a Slurm job array:
#
#   sbatch --array=1-N test.sbatch OUT N [TEST-ARGS...]     (default: the scenes/ folder)
#
# Array task K of N checks the scenes k with k mod N = K - 1 (sorted by path) and writes its
# JUnit report to OUT/junit-K-of-N.xml; test-merge.sbatch joins them into one report. Resubmit
# one shard with the same command and `--array=K`. Exit 3 when an
# expectation failed (the task shows FAILED; its report is written all the same).
#
#SBATCH --job-name=fulcrum-test
#SBATCH --cpus-per-task=1
#SBATCH --time=00:30:00
#SBATCH --requeue
#SBATCH --output=fulcrum-test-%A_%a.out
set -euo pipefail

if [ $# -lt 2 ]; then
    echo "usage: sbatch --array=1-N $0 OUT N [TEST-ARGS...]" >&2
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
fulcrum=${FULCRUM:-fulcrum}
mkdir -p "$out"
index=${SLURM_ARRAY_TASK_ID:?not in a job array: submit with sbatch --array=1-N}
exec "$fulcrum" test "$@" --shard "$index/$count" --threads "${SLURM_CPUS_PER_TASK:-1}" \
    --junit "$out/junit-$index-of-$count.xml"
