#!/bin/bash
# Joins the shards of an N-task `sweep.sbatch` array into the CSV one machine would have
# written (submit it with --dependency=afterany:<array job>; submit-sweep.sh does):
#
#   sbatch --dependency=afterany:1234 sweep-merge.sbatch OUT N MERGED.csv
#
# `fulcrum sweep-merge` refuses, naming the shard file and the run: a missing shard or run, a
# run cut short, a run twice, shards of another sweep (sweep_id). Then resubmit that index
# (`sbatch --array=K sweep.sbatch …`, the same arguments) and this merge again.
#
#SBATCH --job-name=fulcrum-sweep-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:10:00
#SBATCH --output=fulcrum-sweep-merge-%j.out
set -euo pipefail

if [ $# -ne 3 ]; then
    echo "usage: sbatch $0 OUT N MERGED.csv" >&2
    exit 2
fi
out=$1 count=$2 merged=$3
fulcrum=${FULCRUM:-fulcrum}
shopt -s nullglob
shards=("$out"/*-shard-*-of-"$count".csv)
if [ ${#shards[@]} -eq 0 ]; then
    echo "no shard CSVs (*-shard-K-of-$count.csv) in $out" >&2
    exit 1
fi
exec "$fulcrum" sweep-merge "${shards[@]}" --output "$merged"
