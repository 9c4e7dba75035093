# shellcheck shell=bash
# A one-node Slurm cluster on localhost, for tests: `source tests/slurm/cluster.sh`, then
# `cluster_start DIR` (munged, slurmctld and slurmd as root, everything under DIR, ports 16817/8)
# and `cluster_stop` (stops every daemon it started; DIR is the caller's to remove).
# Needs root (slurmd starts jobs as their user) and Debian's slurm-wlm and munge.

cluster_start() {
    local dir=$1 host
    host=$(hostname -s)
    mkdir -p "$dir/state" "$dir/spool" "$dir/munge"
    chmod 700 "$dir/munge"
    mungekey --create --keyfile "$dir/munge/munge.key" --force >/dev/null
    chmod 400 "$dir/munge/munge.key"
    # --force: munged refuses a socket folder others could write to without it (a temp dir
    # under /tmp is under a sticky, world-writable folder).
    munged --force --key-file="$dir/munge/munge.key" --socket="$dir/munge/socket" \
        --pid-file="$dir/munge/munged.pid" --log-file="$dir/munge/munged.log" \
        --seed-file="$dir/munge/munged.seed"
    CLUSTER_MUNGED_PID=$(cat "$dir/munge/munged.pid")
    cat >"$dir/slurm.conf" <<CONF
ClusterName=fulcrum-test
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$dir/munge/socket
CredType=cred/munge
SlurmctldPort=16817
SlurmdPort=16818
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
KillWait=5
MinJobAge=600
InactiveLimit=0
NodeName=$host NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
    export SLURM_CONF="$dir/slurm.conf"
    slurmctld -D -i -f "$SLURM_CONF" >"$dir/slurmctld.out" 2>&1 &
    CLUSTER_SLURMCTLD_PID=$!
    slurmd -D -f "$SLURM_CONF" -N "$host" >"$dir/slurmd.out" 2>&1 &
    CLUSTER_SLURMD_PID=$!
    local _
    for _ in $(seq 60); do
        if sinfo -h -o '%t' 2>/dev/null | grep -qx 'idle'; then return 0; fi
        sleep 0.5
    done
    echo "slurm did not come up in 30 s; its logs:" >&2
    tail -n 20 "$dir"/slurmctld.log "$dir"/slurmd.log "$dir"/*.out >&2 || true
    return 1
}

cluster_stop() {
    local pid
    for pid in ${CLUSTER_SLURMD_PID:-} ${CLUSTER_SLURMCTLD_PID:-}; do
        kill -TERM "$pid" 2>/dev/null || true
    done
    for pid in ${CLUSTER_SLURMD_PID:-} ${CLUSTER_SLURMCTLD_PID:-}; do
        for _ in $(seq 40); do kill -0 "$pid" 2>/dev/null || break; sleep 0.25; done
        kill -KILL "$pid" 2>/dev/null || true
        wait "$pid" 2>/dev/null || true
    done
    if [ -n "${CLUSTER_MUNGED_PID:-}" ]; then
        kill -TERM "$CLUSTER_MUNGED_PID" 2>/dev/null || true
        for _ in $(seq 40); do kill -0 "$CLUSTER_MUNGED_PID" 2>/dev/null || break; sleep 0.25; done
        kill -KILL "$CLUSTER_MUNGED_PID" 2>/dev/null || true
    fi
    CLUSTER_SLURMD_PID='' CLUSTER_SLURMCTLD_PID='' CLUSTER_MUNGED_PID=''
}
