#!/bin/bash
# A one-node Slurm cluster on this machine, for checking the scripts of
# `cargo xtask reproduce-figure1 --emit slurm` against a real slurmctld and slurmd
# (docs/slurm.md). Made for a container without systemd or cgroups: the daemons are started
# directly, processes are tracked by parent pid (proctrack/linuxproc), tasks are not bound
# (task/none). Needs root.
#
#   scripts/slurm-single-node.sh start    install slurm-wlm and munge with apt-get when missing,
#                                         write /etc/slurm/slurm.conf for this host, start
#                                         munged, slurmctld and slurmd, wait until the node is idle
#   scripts/slurm-single-node.sh stop     stop the three daemons (by their pid files)
#   scripts/slurm-single-node.sh status   the daemons' pids and `sinfo`
#
# There is no slurmdbd, so `sacct` has no data: finished jobs are kept in slurmctld for a day
# (MinJobAge, `scontrol show job`) and every job and array task is appended to the job
# completion log /var/log/slurm/jobcomp.log (jobcomp/filetxt) with its start and end times.
set -euo pipefail

CONF=/etc/slurm/slurm.conf
MARK="# Written by scripts/slurm-single-node.sh of mosaud"
LOG_DIR=/var/log/slurm
JOBCOMP=$LOG_DIR/jobcomp.log
CTLD_PID=/run/slurmctld.pid
SLURMD_PID=/run/slurmd.pid
MUNGE_PID=/run/munge/munged.pid
WAIT_S=${SLURM_SINGLE_NODE_WAIT_S:-90}

die() {
    echo "slurm-single-node: $*" >&2
    exit 1
}

running() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

install() {
    if command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v sbatch >/dev/null &&
        command -v munged >/dev/null; then
        return
    fi
    echo "installing slurm-wlm and munge (apt-get)"
    apt-get update -q
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q slurm-wlm munge
}

write_conf() {
    if [ -f "$CONF" ] && ! grep -qF "$MARK" "$CONF"; then
        die "$CONF exists and was not written by this script; move it away first"
    fi
    local host cpus mem
    host=$(hostname -s)
    cpus=$(nproc)
    # The memory slurmd finds (it refuses a node configured with more).
    mem=$(slurmd -C | sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' | head -n 1)
    [ -n "$mem" ] || mem=$(($(awk '/MemTotal/ { print $2 }' /proc/meminfo) / 1024))
    mkdir -p /etc/slurm
    cat >"$CONF" <<EOF
$MARK: one node, this host.
ClusterName=mosaud-check
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
MpiDefault=none
# No systemd, no cgroups: track processes by parent pid, bind nothing.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
# No slurmdbd, so no sacct: a completion record per job and array task instead.
JobCompType=jobcomp/filetxt
JobCompLoc=$JOBCOMP
# Keep finished jobs in slurmctld (scontrol show job) for a day.
MinJobAge=86400
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
# Take CPUs and memory from here, whatever slurmd detects.
SlurmdParameters=config_overrides
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=$CTLD_PID
SlurmdPidFile=$SLURMD_PID
SlurmctldLogFile=$LOG_DIR/slurmctld.log
SlurmdLogFile=$LOG_DIR/slurmd.log
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
    echo "wrote $CONF: node $host, $cpus CPUs, $mem MB"
}

start_munge() {
    if running "$MUNGE_PID"; then return; fi
    if [ ! -s /etc/munge/munge.key ]; then
        mkdir -p /etc/munge
        dd if=/dev/urandom of=/etc/munge/munge.key bs=1 count=1024 status=none
    fi
    mkdir -p /run/munge /var/log/munge /var/lib/munge
    chown munge:munge /etc/munge /etc/munge/munge.key /run/munge /var/log/munge /var/lib/munge
    chmod 0700 /etc/munge
    chmod 0400 /etc/munge/munge.key
    chmod 0755 /run/munge
    runuser -u munge -- /usr/sbin/munged
    local i
    for i in $(seq 1 50); do
        munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && return
        sleep 0.1
    done
    die "munged did not start (see /var/log/munge/munged.log)"
}

start() {
    [ "$(id -u)" -eq 0 ] || die "run as root"
    install
    write_conf
    mkdir -p /var/spool/slurmctld /var/spool/slurmd "$LOG_DIR"
    start_munge
    running "$CTLD_PID" || slurmctld
    running "$SLURMD_PID" || slurmd
    local host state="" i
    host=$(hostname -s)
    for i in $(seq 1 "$WAIT_S"); do
        state=$(sinfo -h -N -n "$host" -o %T 2>/dev/null | head -n 1 || true)
        case "$state" in
            idle | mixed | allocated) break ;;
            down* | drain*) scontrol update nodename="$host" state=resume 2>/dev/null || true ;;
        esac
        sleep 1
    done
    case "$state" in
        idle | mixed | allocated) ;;
        *) die "node $host is '${state:-not known}' after ${WAIT_S}s (see $LOG_DIR/slurmctld.log, slurmd.log)" ;;
    esac
    sinfo
    echo "Slurm is up: node $host $state"
}

stop_pid() { # name pidfile
    running "$2" || return 0
    local pid i
    pid=$(cat "$2")
    kill "$pid"
    for i in $(seq 1 100); do
        kill -0 "$pid" 2>/dev/null || { echo "stopped $1 (pid $pid)"; return 0; }
        sleep 0.1
    done
    echo "$1 (pid $pid) did not stop in 10 s" >&2
    return 1
}

stop() {
    stop_pid slurmd "$SLURMD_PID"
    stop_pid slurmctld "$CTLD_PID"
    stop_pid munged "$MUNGE_PID"
}

status() {
    local d
    for d in munged:$MUNGE_PID slurmctld:$CTLD_PID slurmd:$SLURMD_PID; do
        if running "${d#*:}"; then echo "${d%%:*}: pid $(cat "${d#*:}")"; else echo "${d%%:*}: not running"; fi
    done
    running "$CTLD_PID" && sinfo
    return 0
}

case "${1:-}" in
    start) start ;;
    stop) stop ;;
    status) status ;;
    *) die "usage: $0 start|stop|status" ;;
esac
