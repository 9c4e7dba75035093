#!/bin/bash
# Submits `fulcrum test` as an N-task Slurm array and the join of its JUnit reports:
#
#   crates/fulcrum-cli/slurm/submit-test.sh N OUT [TEST-ARGS...]   (default: scenes/)
#
# The report is OUT/junit.xml (and OUT/summary.md) once the merge job ends; its exit code is
# the verdict (3: an expectation failed). SBATCH_OPTIONS as for submit-sweep.sh.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
if [ $# -lt 2 ]; then
    echo "usage: $0 N OUT [TEST-ARGS...]" >&2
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
# shellcheck disable=SC2086
array=$(sbatch --parsable ${SBATCH_OPTIONS:-} --array="1-$count" --chdir="$PWD" \
    --output="$out/test-%A_%a.out" "$here/test.sbatch" "$out" "$count" "$@")
array=${array%%;*}
# afterany: a shard whose expectation failed (exit 3) still wrote its report.
# shellcheck disable=SC2086
merge=$(sbatch --parsable ${SBATCH_OPTIONS:-} --dependency="afterany:$array" --chdir="$PWD" \
    --output="$out/merge-%j.out" "$here/test-merge.sbatch" "$out" "$count")
echo "test array: job $array ($count tasks); merge: job $merge -> $out/junit.xml"
