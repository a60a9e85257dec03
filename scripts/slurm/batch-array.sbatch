#!/bin/bash
# One Monte Carlo batch as a Slurm job array, one shard per array task:
#
#   sbatch --array=1-N scripts/slurm/batch-array.sbatch SCENARIO TRIALS SEED SHARDS_DIR
#
# Task K of N runs `mobipulator batch SCENARIO --trials TRIALS --seed SEED --shard K/N --resume` into
# SHARDS_DIR/K with one worker thread per CPU of the task. The trials of shard K are those with
# index % N == K − 1, and each one's seed derives from (SEED, index), so the shards together hold
# exactly the trials of one run; `merge.sbatch` joins them. A task that is requeued (node failure,
# preemption, `scontrol requeue`) starts again with --resume: the trials its journal already holds are
# kept and only the rest run. The array's indices must be 1..N without gaps or steps (throttling with
# %M is fine). Relative paths are taken from the folder sbatch was called in.
#
# Environment: MOBIPULATOR, the binary (default: `mobipulator` on PATH); sbatch passes the caller's
# environment on. Options given to sbatch override the defaults below (e.g. --cpus-per-task=1).
#SBATCH --job-name=mobipulator-batch
#SBATCH --cpus-per-task=2
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail

if [[ $# -ne 4 ]]; then
    echo "usage: sbatch --array=1-N batch-array.sbatch SCENARIO TRIALS SEED SHARDS_DIR" >&2
    exit 2
fi
scenario=$1 trials=$2 seed=$3 shards_dir=$4
if [[ -z ${SLURM_ARRAY_TASK_ID:-} ]]; then
    echo "batch-array.sbatch: not an array task; submit it with sbatch --array=1-N" >&2
    exit 2
fi
first=${SLURM_ARRAY_TASK_MIN:?} last=${SLURM_ARRAY_TASK_MAX:?} count=${SLURM_ARRAY_TASK_COUNT:?}
if [[ $first -ne 1 || $count -ne $((last - first + 1)) ]]; then
    echo "batch-array.sbatch: the array must be 1-N without gaps (got $first-$last, $count tasks)" >&2
    exit 2
fi
part=$SLURM_ARRAY_TASK_ID
echo "shard $part/$count of $scenario ($trials trials, seed $seed) on $(hostname)," \
    "restart ${SLURM_RESTART_COUNT:-0}, $(date -u +%FT%TZ)"
exec "${MOBIPULATOR:-mobipulator}" batch "$scenario" --trials "$trials" --seed "$seed" \
    --shard "$part/$count" --jobs "${SLURM_CPUS_PER_TASK:-1}" --out "$shards_dir/$part" --resume
