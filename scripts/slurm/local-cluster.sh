#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for testing the batch scripts: munged, slurmctld and
# slurmd from Debian's packages, listening on 127.0.0.1 only, every file (configuration, key, state,
# logs) under one folder. Nothing in /etc is changed and no system service is started.
#
#   scripts/slurm/local-cluster.sh install   # apt-get the packages when they are missing (root)
#   scripts/slurm/local-cluster.sh up        # install when missing, write the configuration, start
#   scripts/slurm/local-cluster.sh down      # stop the three daemons and remove the folder
#   scripts/slurm/local-cluster.sh env       # the line to eval so sbatch/squeue use this cluster
#
# Environment: MOBIPULATOR_SLURM_DIR (default /tmp/mobipulator-slurm), MOBIPULATOR_SLURM_PORT
# (slurmctld's port, default 6817; slurmd uses the next one).
#
# Runs as root (the daemons run as root: SlurmUser=root), without cgroups: processes are tracked
# through /proc (proctrack/linuxproc), tasks are not confined (task/none), and nothing is accounted.
# Scheduling is per CPU (select/cons_tres, CR_CPU), so the node runs one array task per free CPU.
set -euo pipefail

DIR=${MOBIPULATOR_SLURM_DIR:-/tmp/mobipulator-slurm}
PORT=${MOBIPULATOR_SLURM_PORT:-6817}
NODE=mobipulator1
PACKAGES=(slurmctld slurmd slurm-client munge)

say() { echo "local-cluster: $*" >&2; }
die() {
    say "error: $*"
    exit 1
}

install_packages() {
    local missing=()
    for tool in munged mungekey slurmctld slurmd sbatch squeue scontrol; do
        command -v "$tool" >/dev/null 2>&1 || missing+=("$tool")
    done
    [[ ${#missing[@]} -eq 0 ]] && return 0
    [[ $(id -u) -eq 0 ]] || die "missing ${missing[*]}; installing ${PACKAGES[*]} needs root"
    say "installing ${PACKAGES[*]} (missing: ${missing[*]})"
    local t0=$SECONDS
    # The lock timeout lets an apt-get that another process runs finish first.
    DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=600 update -q >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=600 install -y -q \
        --no-install-recommends "${PACKAGES[@]}" >/dev/null
    say "installed in $((SECONDS - t0)) s"
}

# The node's real hardware as slurmd sees it, without its name and uptime, e.g.
# "CPUs=2 Boards=1 SocketsPerBoard=1 CoresPerSocket=2 ThreadsPerCore=1 RealMemory=24105".
node_hardware() {
    slurmd -C | head -n 1 | tr ' ' '\n' | grep -E '^(CPUs|Boards|SocketsPerBoard|CoresPerSocket|ThreadsPerCore|RealMemory)=' |
        tr '\n' ' '
}

write_config() {
    mkdir -p "$DIR"/{munge,ctld,spool,log}
    # munged wants its socket folder open to all (execute) and its key readable by itself only.
    chmod 755 "$DIR" "$DIR/munge"
    cat >"$DIR/slurm.conf" <<EOF
# Written by scripts/slurm/local-cluster.sh: a one-node test cluster on loopback.
ClusterName=mobipulator
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort=$PORT
SlurmdPort=$((PORT + 1))
CommunicationParameters=NoCtldInAddrAny,NoInAddrAny
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$DIR/munge/munge.socket
StateSaveLocation=$DIR/ctld
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$DIR/log/jobcomp.log
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
# A job whose dependency can no longer be met (a shard failed) is cancelled, not left pending.
DependencyParameters=kill_invalid_depend
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
SlurmctldTimeout=30
SlurmdTimeout=30
InactiveLimit=0
KillWait=5
MinJobAge=600
NodeName=$NODE NodeHostname=localhost NodeAddr=127.0.0.1 $(node_hardware) State=UNKNOWN
PartitionName=debug Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
EOF
}

pid_alive() { [[ -f $1 ]] && kill -0 "$(cat "$1")" 2>/dev/null; }

wait_for() { # wait_for SECONDS DESCRIPTION COMMAND...
    local limit=$1 what=$2
    shift 2
    local t=0
    until "$@" >/dev/null 2>&1; do
        ((t++ < limit * 4)) || return 1
        sleep 0.25
    done
    say "$what after $((t / 4)).$((t % 4 * 25)) s"
}

no_jobs() { ! squeue -h 2>/dev/null | grep -q .; }

# The slurmstepd processes that belong to this cluster: their environment names its slurm.conf.
stepd_pids() {
    local pid
    for pid in $(pgrep -x slurmstepd || true); do
        tr '\0' '\n' <"/proc/$pid/environ" 2>/dev/null | grep -qxF "SLURM_CONF=$DIR/slurm.conf" && echo "$pid"
    done
    return 0
}

node_idle() { scontrol show node "$NODE" | grep -qE 'State=(IDLE|MIXED|ALLOCATED)'; }

up() {
    install_packages
    if pid_alive "$DIR/slurmctld.pid" || pid_alive "$DIR/slurmd.pid" || pid_alive "$DIR/munge/munged.pid"; then
        die "a cluster is already running in $DIR (run '$0 down' first)"
    fi
    rm -rf "$DIR"
    write_config
    export SLURM_CONF=$DIR/slurm.conf
    mungekey --create --keyfile="$DIR/munge/munge.key" --force
    chmod 400 "$DIR/munge/munge.key"
    munged --socket="$DIR/munge/munge.socket" --key-file="$DIR/munge/munge.key" \
        --pid-file="$DIR/munge/munged.pid" --log-file="$DIR/log/munged.log" \
        --seed-file="$DIR/munge/munged.seed" ||
        { cat "$DIR/log/munged.log" >&2 2>/dev/null; die "munged did not start"; }
    # -c: a cold start, no job state from an earlier cluster in this folder.
    slurmctld -c || { tail -n 20 "$DIR/log/slurmctld.log" >&2; die "slurmctld did not start"; }
    wait_for 30 "slurmctld answers" scontrol ping ||
        { tail -n 20 "$DIR/log/slurmctld.log" >&2; die "slurmctld does not answer"; }
    slurmd -N "$NODE" || { tail -n 20 "$DIR/log/slurmd.log" >&2; die "slurmd did not start"; }
    wait_for 60 "node $NODE ready" node_idle || {
        scontrol show node "$NODE" >&2
        tail -n 20 "$DIR/log/slurmd.log" >&2
        die "node $NODE did not become idle"
    }
    say "up in $DIR; use it with: export SLURM_CONF=$DIR/slurm.conf"
}

stop_daemon() { # stop_daemon NAME PIDFILE
    local name=$1 pidfile=$2 pid
    [[ -f $pidfile ]] || return 0
    pid=$(cat "$pidfile")
    if kill -0 "$pid" 2>/dev/null; then
        kill -TERM "$pid" 2>/dev/null || true
        for _ in $(seq 1 40); do
            kill -0 "$pid" 2>/dev/null || break
            sleep 0.25
        done
        if kill -0 "$pid" 2>/dev/null; then
            say "$name ($pid) did not stop in 10 s; killing it"
            kill -KILL "$pid" 2>/dev/null || true
        fi
    fi
}

down() {
    if [[ -d $DIR ]]; then
        export SLURM_CONF=$DIR/slurm.conf
        # Jobs still running are cancelled and given a few seconds to end before the node stops.
        if pid_alive "$DIR/slurmctld.pid"; then
            scancel --quiet --full --user=root 2>/dev/null || true
            wait_for 10 "jobs ended" no_jobs || say "jobs still queued; stopping anyway"
        fi
        stop_daemon slurmd "$DIR/slurmd.pid"
        stop_daemon slurmctld "$DIR/slurmctld.pid"
        stop_daemon munged "$DIR/munge/munged.pid"
        # A job step's slurmstepd outlives slurmd by design; end those of this cluster only.
        for pid in $(stepd_pids); do
            say "ending slurmstepd $pid of this cluster"
            kill -KILL "$pid" 2>/dev/null || true
        done
        rm -rf "$DIR"
    fi
    say "down"
}

case "${1:-}" in
install) install_packages ;;
up) up ;;
down) down ;;
env) echo "export SLURM_CONF=$DIR/slurm.conf" ;;
*)
    echo "usage: $0 install|up|down|env" >&2
    exit 2
    ;;
esac
