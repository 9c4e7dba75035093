#!/bin/bash
# Submits a sweep as an N-task Slurm array and its merge as a job that waits for it (give OUT
# and the scene as absolute paths where jobs may start in another folder):
#
#   crates/fulcrum-cli/slurm/submit-sweep.sh N OUT SWEEP-ARGS...
#   e.g. … submit-sweep.sh 8 out/sweep scenes/circle.toml --set sensors.wrist_noise_std_deg=0.1,0.5 --seeds 20
#
# Prints the two job ids; the merged CSV is OUT/merged.csv. Extra sbatch options for both jobs
# (a partition, an account) go in SBATCH_OPTIONS, e.g. SBATCH_OPTIONS="--partition=short".
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
if [ $# -lt 3 ]; then
    echo "usage: $0 N OUT SWEEP-ARGS..." >&2
    exit 2
fi
count=$1 out=$2
shift 2
case $count in '' | *[!0-9]*) echo "N = '$count': a whole number of shards ≥ 1" >&2; exit 2 ;; esac
count=$((10#$count)) # 02 is 2: the shards' file names say 2
[ "$count" -ge 1 ] || { echo "N = $count: a whole number of shards ≥ 1" >&2; exit 2; }
# The shard's flags are this script's: the same flag in the arguments would make every task fail.
for a in "$@"; do
    case $a in
    --shard | --shard=* | --out | --out=* | --resume | --overwrite | --no-plots | --threads | --threads=* | --junit | --junit=*)
        echo "argument $a: this script sets --shard, --out, --resume, --no-plots, --threads and --junit itself" >&2
        exit 2
        ;;
    esac
done

mkdir -p "$out"
# shellcheck disable=SC2086 # SBATCH_OPTIONS is a list of options
array=$(sbatch --parsable ${SBATCH_OPTIONS:-} --array="1-$count" --chdir="$PWD" \
    --output="$out/sweep-%A_%a.out" "$here/sweep.sbatch" "$out" "$count" "$@")
array=${array%%;*}
# afterany, not afterok: a task requeued after a cancel or a failure marks afterok on the array
# as never satisfiable, even once it succeeds. The merge is the check that every run is there
# (it fails naming the missing shard's runs; resubmit that index, then the merge).
# shellcheck disable=SC2086
merge=$(sbatch --parsable ${SBATCH_OPTIONS:-} --dependency="afterany:$array" --chdir="$PWD" \
    --output="$out/merge-%j.out" "$here/sweep-merge.sbatch" "$out" "$count" "$out/merged.csv")
echo "sweep array: job $array ($count tasks); merge: job $merge -> $out/merged.csv"
