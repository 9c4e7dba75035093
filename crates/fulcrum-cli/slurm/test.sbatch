#!/bin/bash
# One shard of `fulcrum test` (the scenes' expectations) per task of a Slurm job array:
#
#   sbatch --array=1-4 test.sbatch OUT [TEST-ARGS...]     (default: the scenes/ folder)
#
# Task K of N checks the scenes k with k mod N = K - 1 (sorted by path) and writes its JUnit
# report to OUT/junit-K-of-N.xml; test-merge.sbatch joins them into one report. Exit 3 when an
# expectation failed (the task shows FAILED; its report is written all the same).
#
#SBATCH --job-name=fulcrum-test
#SBATCH --cpus-per-task=1
#SBATCH --time=00:30:00
#SBATCH --requeue
#SBATCH --output=fulcrum-test-%A_%a.out
set -euo pipefail

if [ $# -lt 1 ]; then
    echo "usage: sbatch --array=1-N $0 OUT [TEST-ARGS...]" >&2
    exit 2
fi
out=$1
shift
fulcrum=${FULCRUM:-fulcrum}
mkdir -p "$out"
count=${SLURM_ARRAY_TASK_COUNT:?not in a job array: submit with sbatch --array=1-N}
index=$((SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN + 1))
exec "$fulcrum" test "$@" --shard slurm --threads "${SLURM_CPUS_PER_TASK:-1}" \
    --junit "$out/junit-$index-of-$count.xml"
