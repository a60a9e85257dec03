#!/usr/bin/env bash
# Submits a batch as a Slurm job array of N shards and the merge that waits for all of them:
#
#   scripts/slurm/submit.sh SCENARIO TRIALS SEED N OUT
#
# writes the shards to OUT/shards/1..N and the merged batch to OUT, and prints the two job ids
# ("ARRAY_ID MERGE_ID"). CPUS_PER_TASK (default 2) sets each task's CPUs and worker threads;
# SBATCH_OPTIONS adds options to both sbatch calls (e.g. "--partition=short --time=1:00:00").
set -euo pipefail

if [[ $# -ne 5 ]]; then
    echo "usage: $0 SCENARIO TRIALS SEED N OUT" >&2
    exit 2
fi
scenario=$1 trials=$2 seed=$3 n=$4 out=$5
here=$(cd "$(dirname "$0")" && pwd)
[[ -f $scenario ]] || { echo "$0: no scenario file '$scenario'" >&2; exit 2; }
[[ $n =~ ^[1-9][0-9]*$ ]] || { echo "$0: N must be a positive whole number, not '$n'" >&2; exit 2; }
mkdir -p "$out/shards"
# shellcheck disable=SC2086 # SBATCH_OPTIONS is a list of words
array=$(sbatch --parsable ${SBATCH_OPTIONS:-} --array="1-$n" --cpus-per-task="${CPUS_PER_TASK:-2}" \
    --output="$out/shards/slurm-%A_%a.out" \
    "$here/batch-array.sbatch" "$scenario" "$trials" "$seed" "$out/shards")
array=${array%%;*}
# shellcheck disable=SC2086
merge=$(sbatch --parsable ${SBATCH_OPTIONS:-} --dependency="afterok:$array" \
    --output="$out/slurm-merge-%j.out" "$here/merge.sbatch" "$out/shards" "$out")
merge=${merge%%;*}
echo "$array $merge"
