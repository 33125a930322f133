#!/usr/bin/env bash
# A private single-node Slurm cluster (munged + slurmctld + slurmd) living
# entirely inside one folder, for the batch tests.
#
#   cluster.sh start DIR   start it; prints "SLURM_CONF=DIR/slurm.conf" on stdout
#   cluster.sh stop DIR    stop what "start DIR" started (idempotent)
#
# Nothing outside DIR is written: no /etc/slurm, /etc/munge, /run/munge.
# Exit 77 (the "skipped" code of ctest/automake) when not root, because slurmd
# has to run as root to launch jobs.
set -euo pipefail

prog=cluster.sh
wait_secs=30 # bound for "node idle" and for daemons to exit

die() {
    echo "$prog: $*" >&2
    exit 1
}

usage() {
    echo "usage: $prog start|stop DIR" >&2
    exit 2
}

# Print the pid recorded in FILE if that process is alive, is the program we
# expect and was started on a path under DIR: a stale pid file whose pid got
# reused, or another cluster's daemon, must never be signalled.
live_pid() {
    local file=$1 name=$2 dir=$3 pid comm args
    [[ -r $file ]] || return 1
    pid=$(tr -dc '0-9' <"$file")
    [[ -n $pid ]] || return 1
    comm=$(cat "/proc/$pid/comm" 2>/dev/null) || return 1
    [[ $comm == "$name" ]] || return 1
    args=$(tr '\0' ' ' <"/proc/$pid/cmdline" 2>/dev/null) || return 1
    [[ $args == *"$dir/"* ]] || return 1
    echo "$pid"
}

# Running, i.e. neither gone nor a zombie waiting for init to reap it.
running() {
    local stat
    stat=$(cat "/proc/$1/stat" 2>/dev/null) || return 1
    stat=${stat##*) }
    [[ ${stat%% *} != Z ]]
}

# TERM, then KILL after a bounded wait; only the pid from our own pid file.
stop_daemon() {
    local file=$1 name=$2 dir=$3 pid i
    if pid=$(live_pid "$file" "$name" "$dir"); then
        kill -TERM "$pid" 2>/dev/null || true
        for ((i = 0; i < wait_secs * 10; i++)); do
            running "$pid" || break
            sleep 0.1
        done
        if running "$pid"; then
            echo "$prog: $name ($pid) ignored TERM, killing" >&2
            kill -KILL "$pid" 2>/dev/null || true
            sleep 0.2
        fi
    fi
    rm -f "$file"
}

do_stop() {
    local dir=$1 i
    [[ -d $dir ]] || return 0
    dir=$(cd "$dir" && pwd -P)
    # Jobs run under slurmstepd, which outlives slurmd; cancel them while the
    # controller is still up so that nothing of ours survives the cluster.
    if [[ -f $dir/slurm.conf ]] && live_pid "$dir/slurmctld.pid" slurmctld "$dir" >/dev/null; then
        export SLURM_CONF=$dir/slurm.conf
        timeout 10 scancel --partition=batch >/dev/null 2>&1 || true
        for ((i = 0; i < wait_secs * 2; i++)); do
            [[ -z $(timeout 5 squeue -h -t R,CG,CF,S -o %i 2>/dev/null) ]] && break
            sleep 0.5
        done
    fi
    stop_daemon "$dir/slurmd.pid" slurmd "$dir"
    stop_daemon "$dir/slurmctld.pid" slurmctld "$dir"
    stop_daemon "$dir/munge/munged.pid" munged "$dir"
}

# On a failed start: show why, and leave nothing running.
fail_start() {
    local dir=$1 reason=$2 f
    for f in "$dir"/munge/munged.log "$dir"/slurmctld.{out,log} "$dir"/slurmd.{out,log}; do
        [[ -s $f ]] || continue
        echo "==> $f (tail) <==" >&2
        tail -n 25 "$f" >&2
    done
    do_stop "$dir"
    die "start failed: $reason"
}

port_in_use() {
    ss -Htln "sport = :$1" 2>/dev/null | grep -q .
}

# Two consecutive free TCP ports (slurmctld, slurmd) away from the defaults
# 6817/6818, so a system Slurm (if any) and we never collide.
pick_ports() {
    local p
    for ((p = 17000 + RANDOM % 2000 * 2; p < 29000; p += 2)); do
        if ! port_in_use "$p" && ! port_in_use "$((p + 1))"; then
            echo "$p"
            return 0
        fi
    done
    return 1
}

do_start() {
    local dir=$1 host cpus mem_kb mem_mb ctld_port name i state
    if [[ $(id -u) -ne 0 ]]; then
        echo "$prog: needs root to run slurmd (skipped)" >&2
        exit 77
    fi
    for name in munged slurmctld slurmd sinfo ss; do
        command -v "$name" >/dev/null || die "$name not found"
    done
    mkdir -p "$dir"
    dir=$(cd "$dir" && pwd -P) # daemons chdir; every path must be absolute

    # A crashed earlier run may have left daemons or pid files behind.
    do_stop "$dir"

    # Every start is a fresh cluster: no jobs, logs or credentials of a
    # previous run in DIR.
    rm -rf "$dir/state" "$dir/spool"
    rm -f "$dir"/slurm*.log "$dir"/slurm*.out "$dir/jobcomp.txt" "$dir/munge/munged.log"
    mkdir -p "$dir/munge" "$dir/state" "$dir/spool"
    # munged wants a socket dir others can enter but not write, and a key
    # only its owner can read.
    chmod 0755 "$dir/munge"
    rm -f "$dir/munge/munge.key" "$dir/munge/munge.socket.2"*
    if command -v mungekey >/dev/null; then
        mungekey --create --keyfile="$dir/munge/munge.key" >/dev/null 2>&1 ||
            dd if=/dev/urandom of="$dir/munge/munge.key" bs=1 count=1024 status=none
    else
        dd if=/dev/urandom of="$dir/munge/munge.key" bs=1 count=1024 status=none
    fi
    chmod 0400 "$dir/munge/munge.key"

    # --force: carry on where munged would refuse a path it finds insecure
    # (say DIR in a group-writable tree); this munged serves only us.
    munged --force \
        --socket="$dir/munge/munge.socket.2" \
        --key-file="$dir/munge/munge.key" \
        --pid-file="$dir/munge/munged.pid" \
        --log-file="$dir/munge/munged.log" \
        --seed-file="$dir/munge/munged.seed" ||
        fail_start "$dir" "munged did not start"
    for ((i = 0; i < 50; i++)); do
        [[ -S $dir/munge/munge.socket.2 ]] && break
        sleep 0.1
    done
    [[ -S $dir/munge/munge.socket.2 ]] || fail_start "$dir" "munged socket did not appear"

    host=$(hostname -s)
    cpus=$(nproc)
    mem_kb=$(awk '/^MemTotal:/ {print $2}' /proc/meminfo)
    mem_mb=$((mem_kb * 9 / 10240)) # below MemTotal, or slurmd drains the node
    ctld_port=$(pick_ports) || fail_start "$dir" "no free TCP ports"

    cat >"$dir/slurm.conf" <<EOF
# Generated by tests/slurm/cluster.sh; private to $dir.
ClusterName=t$$$(date +%s)
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$((ctld_port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.socket.2
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
# Not the default plugstack.conf next to slurm.conf, nor /etc/slurm's.
PlugStackConfig=$dir/plugstack.conf
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
# Without a default, a job without --mem gets the whole node and array tasks
# run one at a time.
DefMemPerCPU=$((mem_mb / cpus))
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
# Keep finished jobs in slurmctld memory so "scontrol show job" sees them.
MinJobAge=3600
MaxJobCount=100000
KillWait=5
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$dir/jobcomp.txt
SchedulerType=sched/backfill
# Start jobs within ~1 s instead of the default batching delay of 3 s.
SchedulerParameters=batch_sched_delay=0,bf_interval=1
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=batch Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
    : >"$dir/plugstack.conf"

    export SLURM_CONF=$dir/slurm.conf
    # Daemons fork themselves and write their pid files; -c: start without
    # looking for saved state.
    slurmctld -f "$SLURM_CONF" -c >>"$dir/slurmctld.out" 2>&1 ||
        fail_start "$dir" "slurmctld did not start"
    slurmd -f "$SLURM_CONF" >>"$dir/slurmd.out" 2>&1 ||
        fail_start "$dir" "slurmd did not start"

    for ((i = 0; i < wait_secs * 2; i++)); do
        state=$(timeout 5 sinfo -h -N -n "$host" -o '%t' 2>/dev/null || true)
        if [[ $state == idle ]]; then
            echo "SLURM_CONF=$SLURM_CONF"
            return 0
        fi
        # A daemon that died (bad config, port taken) will not come back.
        if ((i > 4)); then
            live_pid "$dir/slurmctld.pid" slurmctld "$dir" >/dev/null ||
                fail_start "$dir" "slurmctld exited"
            live_pid "$dir/slurmd.pid" slurmd "$dir" >/dev/null ||
                fail_start "$dir" "slurmd exited"
        fi
        sleep 0.5
    done
    fail_start "$dir" "node $host not idle after ${wait_secs}s (state: ${state:-none})"
}

[[ $# -eq 2 && -n $2 ]] || usage
case $1 in
start) do_start "$2" ;;
stop) do_stop "$2" ;;
*) usage ;;
esac
