#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for trying and testing lmpflow's cluster paths for
# real (Debian's slurm-wlm and munge; root; no systemd needed).
#
#   cluster/slurm.sh start    install (apt) if missing, write slurm.conf, start munged,
#                             slurmctld and slurmd, wait until the node is idle
#   cluster/slurm.sh stop     stop the three daemons by their PID files
#   cluster/slurm.sh status   sinfo of the running cluster
#   cluster/slurm.sh env      the line to source: export SLURM_CONF=...
#
# Everything lives in $LMPFLOW_SLURM_DIR (default /tmp/lmpflow-slurm): slurm.conf, spool and
# state folders, logs, PID files; munged's socket, log and PID file in $LMPFLOW_MUNGE_DIR
# (default /tmp/lmpflow-munge: munged runs as the munge user, which must reach it). The
# system's /etc/slurm is not touched; clients (sbatch, squeue, dask-jobqueue) find this
# cluster through SLURM_CONF.
set -euo pipefail
DIR=${LMPFLOW_SLURM_DIR:-/tmp/lmpflow-slurm}
MUNGE=${LMPFLOW_MUNGE_DIR:-/tmp/lmpflow-munge}
CONF=$DIR/slurm.conf
export SLURM_CONF=$CONF

install() {
    command -v slurmctld >/dev/null && command -v munged >/dev/null && return
    [ "$(id -u)" = 0 ] || { echo "slurm.sh: installing needs root (apt-get)" >&2; exit 1; }
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q slurm-wlm munge >/dev/null
}

write_conf() {
    local host cpus mem
    host=$(hostname -s)
    cpus=$(nproc)
    mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 512 ))
    mkdir -p "$DIR"/ctld "$DIR"/d "$MUNGE"
    cat > "$CONF" <<CONF
# written by lmpflow cluster/slurm.sh for host $host
ClusterName=lmpflow
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
ReturnToService=2
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
StateSaveLocation=$DIR/ctld
SlurmdSpoolDir=$DIR/d
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/slurmctld.log
SlurmdLogFile=$DIR/slurmd.log
SlurmctldPort=6817
SlurmdPort=6818
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
CONF
}

running() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

start() {
    install
    write_conf
    chown munge:munge "$MUNGE"
    if ! running "$MUNGE"/munged.pid; then
        runuser -u munge -- /usr/sbin/munged --socket="$MUNGE"/munge.socket \
            --pid-file="$MUNGE"/munged.pid --log-file="$MUNGE"/munged.log \
            --seed-file="$MUNGE"/munged.seed
    fi
    # the daemons and clients find munged through this socket (plugin option of auth/munge)
    grep -q '^AuthInfo' "$CONF" || echo "AuthInfo=socket=$MUNGE/munge.socket" >> "$CONF"
    running "$DIR"/slurmctld.pid || slurmctld -f "$CONF"
    running "$DIR"/slurmd.pid || slurmd -f "$CONF"
    for _ in $(seq 100); do
        if sinfo -h -o %T 2>/dev/null | grep -qx idle; then
            echo "slurm.sh: one-node cluster up ($(hostname -s), $(nproc) CPUs); export SLURM_CONF=$CONF"
            return
        fi
        sleep 0.2
    done
    echo "slurm.sh: the node did not become idle; logs in $DIR" >&2
    sinfo >&2 || true
    exit 1
}

stop() {
    for f in "$DIR"/slurmd.pid "$DIR"/slurmctld.pid "$MUNGE"/munged.pid; do
        if running "$f"; then
            pid=$(cat "$f")
            kill "$pid"
            for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        fi
        rm -f "$f"
    done
    echo "slurm.sh: stopped"
}

case "${1:-}" in
    start) start ;;
    stop) stop ;;
    status) sinfo ;;
    env) echo "export SLURM_CONF=$CONF" ;;
    *) echo "usage: cluster/slurm.sh start|stop|status|env" >&2; exit 2 ;;
esac
