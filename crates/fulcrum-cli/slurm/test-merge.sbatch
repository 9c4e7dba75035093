#!/bin/bash
# Joins the JUnit reports of an N-task `test.sbatch` array into one (submit it with
# --dependency=afterany:<array job>: a shard whose expectation failed still wrote its report):
#
#   sbatch --dependency=afterany:1234 test-merge.sbatch OUT N
#
# Writes OUT/junit.xml and OUT/summary.md; exit 3 when an expectation failed in any shard, 1
# when a shard's report is missing, cut short or of another run (named).
#
#SBATCH --job-name=fulcrum-test-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:10:00
#SBATCH --output=fulcrum-test-merge-%j.out
set -euo pipefail

if [ $# -ne 2 ]; then
    echo "usage: sbatch $0 OUT N" >&2
    exit 2
fi
out=$1 count=$2
fulcrum=${FULCRUM:-fulcrum}
reports=()
for k in $(seq "$count"); do reports+=("$out/junit-$k-of-$count.xml"); done
exec "$fulcrum" test-merge "${reports[@]}" --junit "$out/junit.xml" --summary-md "$out/summary.md"
