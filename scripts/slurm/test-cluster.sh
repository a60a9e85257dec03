#!/usr/bin/env bash
# End-to-end test of the Slurm scripts on a real (one-node, loopback) Slurm cluster: brings the
# cluster up (installing slurmctld, slurmd, slurm-client and munge when missing), runs a short batch
# once locally, submits the same batch as a 3-task job array plus the merge that depends on it, and
# requeues one task while it runs, so that task finishes through --resume. Passes when every job
# completed and the merged trials.csv, summary.csv and batch.toml are byte-identical to the local
# run's. The cluster is brought down however the test ends.
#
#   scripts/slurm/test-cluster.sh            # exit 0 pass, 1 fail
#
# Environment: MOBIPULATOR (the binary; default target/release/mobipulator, built when missing),
# SLURM_TEST_TIMEOUT_S (seconds the jobs may take from submission; default 150), MOBIPULATOR_SLURM_PORT (default 6827, away from a cluster
# that local-cluster.sh may run on its default port).
set -euo pipefail

root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
work=$(mktemp -d /tmp/mobipulator-slurm-test.XXXXXX)
# munged needs every folder above its socket open to all.
chmod 755 "$work"
export MOBIPULATOR_SLURM_DIR=$work/cluster
export MOBIPULATOR_SLURM_PORT=${MOBIPULATOR_SLURM_PORT:-6827}
export SLURM_CONF=$MOBIPULATOR_SLURM_DIR/slurm.conf
timeout_s=${SLURM_TEST_TIMEOUT_S:-150}
scenario=scenarios/hexagon_closed_loop.toml
trials=9
seed=5
shards=3
t_start=$SECONDS

fail() {
    echo "slurm cluster test: FAIL: $*"
    echo "slurm: 0 passed, 1 failed"
    for log in "$work"/out/shards/slurm-*.out "$work"/out/slurm-merge-*.out; do
        [[ -f $log ]] && { echo "--- $log"; tail -n 20 "$log"; }
    done
    for log in "$MOBIPULATOR_SLURM_DIR"/log/slurmctld.log "$MOBIPULATOR_SLURM_DIR"/log/slurmd.log; do
        [[ -f $log ]] && { echo "--- $log (last lines)"; tail -n 15 "$log"; }
    done
    exit 1
}
cleanup() {
    scripts/slurm/local-cluster.sh down >/dev/null 2>&1 || true
    rm -rf "$work"
}
trap cleanup EXIT
trap 'fail "interrupted"' INT TERM

if [[ -z ${MOBIPULATOR:-} ]]; then
    export MOBIPULATOR=$root/target/release/mobipulator
    [[ -x $MOBIPULATOR ]] || cargo build --release --quiet || fail "cargo build failed"
fi
[[ -x $MOBIPULATOR ]] || fail "no binary at '$MOBIPULATOR'"

scripts/slurm/local-cluster.sh up || fail "the cluster did not come up"
t_up=$SECONDS

"$MOBIPULATOR" batch "$scenario" --trials "$trials" --seed "$seed" --jobs 2 --out "$work/local" \
    >/dev/null || fail "the local batch failed"
t_local=$SECONDS

# One CPU per task: the 2-CPU node runs two shards at once and the third after.
read -r array merge < <(CPUS_PER_TASK=1 scripts/slurm/submit.sh "$scenario" "$trials" "$seed" \
    "$shards" "$work/out") || fail "submitting failed"
[[ -n ${array:-} && -n ${merge:-} ]] || fail "submit.sh printed no job ids"
echo "slurm cluster test: array job $array, merge job $merge"
t_submit=$SECONDS

# Requeue task 1 once it has journaled a trial: it must finish by resuming its journal.
requeued=no
journal=$work/out/shards/1/trials.journal.csv
while ((SECONDS - t_submit < timeout_s)); do
    if [[ -f $journal ]] && (($(grep -cv '^#' "$journal" || true) >= 2)); then
        scontrol requeue "${array}_1" || fail "scontrol requeue ${array}_1 failed"
        requeued=yes
        # Slurm holds a requeued job back for about two minutes; once it is pending again, let it
        # start at once.
        for _ in $(seq 1 100); do
            if scontrol -o show job "${array}_1" | grep -q 'JobState=PENDING'; then
                scontrol update jobid="${array}_1" StartTime=now || fail "could not release ${array}_1"
                break
            fi
            sleep 0.1
        done
        break
    fi
    [[ -f $work/out/shards/1/trials.csv ]] && break
    sleep 0.1
done

[[ $requeued == yes ]] || fail "task 1 ended before it could be requeued"

while squeue -h -j "$array,$merge" 2>/dev/null | grep -q .; do
    ((SECONDS - t_submit < timeout_s)) || { squeue -j "$array,$merge"; fail "jobs still queued after $timeout_s s"; }
    sleep 0.5
done

# One line per array task and one for the merge (finished jobs stay known for MinJobAge).
jobs=$( (scontrol -o show job "$array" && scontrol -o show job "$merge") 2>&1 || true)
n_completed=$(grep -c 'JobState=COMPLETED' <<<"$jobs" || true)
((n_completed == shards + 1)) ||
    fail "$n_completed of $((shards + 1)) jobs completed: $(grep -oE '^JobId=[0-9]+|ArrayTaskId=[0-9]+|JobState=[A-Z_]+' <<<"$jobs" | tr '\n' ' ')"

for f in trials.csv summary.csv batch.toml; do
    [[ -f $work/out/$f ]] || fail "the merge wrote no $f"
    cmp -s "$work/local/$f" "$work/out/$f" || fail "merged $f differs from the local run's: $(cmp "$work/local/$f" "$work/out/$f")"
done
restarts=$(scontrol -o show job "${array}_1" | grep -o 'Restarts=[0-9]*' || true)

echo "slurm cluster test: PASS: $shards-task array + merge of $trials trials of $scenario are" \
    "byte-identical to one local run (trials.csv, summary.csv, batch.toml); task 1 requeued: $requeued" \
    "($restarts); $((SECONDS - t_start)) s in all (cluster up $((t_up - t_start)) s, local batch" \
    "$((t_local - t_up)) s, on the cluster $((SECONDS - t_local)) s)"
echo "slurm: 1 passed, 0 failed"
