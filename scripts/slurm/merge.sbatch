#!/bin/bash
# Joins the shards of a `batch-array.sbatch` array into the files one run of the whole batch writes
# (trials.csv, summary.csv, batch.toml, and loci/ if the shards have them). Submit it to start when
# every array task has succeeded:
#
#   sbatch --dependency=afterok:ARRAY_JOB_ID scripts/slurm/merge.sbatch SHARDS_DIR OUT
#
# `mobipulator merge` refuses shards of different batches, a missing shard, or a trial missing or
# repeated, so a merge that succeeds holds each trial of the batch exactly once. The merged files
# are wholly the shards', so a requeued merge replaces what an interrupted one wrote (`--force`).
#
# Environment: MOBIPULATOR, the binary (default: `mobipulator` on PATH).
#SBATCH --job-name=mobipulator-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%j.out
set -euo pipefail

if [[ $# -ne 2 ]]; then
    echo "usage: sbatch --dependency=afterok:ARRAY_JOB_ID merge.sbatch SHARDS_DIR OUT" >&2
    exit 2
fi
shards_dir=$1 out=$2
shopt -s nullglob
shards=("$shards_dir"/*/)
if [[ ${#shards[@]} -eq 0 ]]; then
    echo "merge.sbatch: no shard folders in '$shards_dir'" >&2
    exit 1
fi
exec "${MOBIPULATOR:-mobipulator}" merge "${shards[@]}" --out "$out" --force
