#!/usr/bin/env bash
# A real two-node Slurm cluster on this one host, for the Slurm executor's
# integration tests (issue #14): Debian's slurmctld, two slurmd posing as
# nodes n1 and n2 (each with a share of the CPUs), munge for authentication.
#
#   .ci/slurm.sh start    install (apt-get, root) if missing, configure, start, wait until both nodes are idle
#   .ci/slurm.sh stop     stop the daemons (slurmd, slurmctld, munged) and remove the cgroup dirs they leave
#   .ci/slurm.sh status   sinfo
#
# Needs root (the daemons run as root, SlurmUser=root). Facts behind each
# setting: ../shared/research/slurm-local.md. Final job states come from
# squeue while a job is recent (MinJobAge) and from `sacct -c` (the
# jobcomp/filetxt log) after that; accounting storage is off, as on a
# cluster where `sacct` is not offered to users.
set -euo pipefail

STATE=/var/lib/slurm/slurmctld
CONF=/etc/slurm/slurm.conf

need_root() {
    if [ "$(id -u)" != 0 ]; then
        echo "slurm.sh: must run as root (it installs packages and starts daemons)" >&2
        exit 1
    fi
}

install_packages() {
    if command -v slurmctld >/dev/null && command -v slurmd >/dev/null \
        && command -v sbatch >/dev/null && command -v munged >/dev/null; then
        return
    fi
    echo "slurm.sh: installing slurmctld slurmd slurm-client munge (apt-get)"
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y --no-install-recommends slurmctld slurmd slurm-client munge >/dev/null \
        || { apt-get update >/dev/null && apt-get install -y --no-install-recommends slurmctld slurmd slurm-client munge >/dev/null; }
}

write_config() {
    local host cpus mem per_node_mem
    host=$(hostname -s)
    cpus=$(nproc)
    mem=$(awk '/MemTotal/ {print int($2 / 1024)}' /proc/meminfo)
    # two nodes, each with half the CPUs (at least one) and a quarter of the memory
    local node_cpus=$(( cpus / 2 > 0 ? cpus / 2 : 1 ))
    per_node_mem=$(( mem / 4 ))
    # the cgroup plugins give OUT_OF_MEMORY states; where cgroup v1 is not writable, linuxproc
    local proctrack=proctrack/linuxproc task=task/none
    if [ -w /sys/fs/cgroup/memory ] && [ -w /sys/fs/cgroup/freezer ]; then
        proctrack=proctrack/cgroup task=task/cgroup
        cat >/etc/slurm/cgroup.conf <<EOF
CgroupPlugin=cgroup/v1
ConstrainRAMSpace=yes
ConstrainSwapSpace=no
EOF
    else
        rm -f /etc/slurm/cgroup.conf
    fi
    mkdir -p /etc/slurm /var/log/slurm "$STATE"
    cat >"$CONF" <<EOF
# written by repro's .ci/slurm.sh: two nodes on host $host
ClusterName=ci
SlurmctldHost=$host
SlurmUser=root
AuthType=auth/munge
MpiDefault=none
ProctrackType=$proctrack
TaskPlugin=$task
JobAcctGatherType=jobacct_gather/linux
JobAcctGatherFrequency=task=2
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
DefMemPerCPU=1024
ReturnToService=2
StateSaveLocation=$STATE
SlurmdSpoolDir=/var/lib/slurm/slurmd.%n
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.%n.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.%n.log
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=/var/log/slurm/jobcomp.log
MinJobAge=300
KillWait=5
DependencyParameters=kill_invalid_depend
NodeName=n1 NodeHostname=$host NodeAddr=127.0.0.1 Port=17001 CPUs=$node_cpus RealMemory=$per_node_mem State=UNKNOWN
NodeName=n2 NodeHostname=$host NodeAddr=127.0.0.1 Port=17002 CPUs=$node_cpus RealMemory=$per_node_mem State=UNKNOWN
PartitionName=debug Nodes=n1,n2 Default=YES MaxTime=INFINITE State=UP
EOF
}

pid_alive() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

start() {
    need_root
    install_packages
    stop quiet
    write_config
    # a fresh controller state: no jobs recovered from an earlier start
    rm -rf "${STATE:?}"/* /var/lib/slurm/slurmd.n1 /var/lib/slurm/slurmd.n2
    : >/var/log/slurm/jobcomp.log
    if [ ! -s /etc/munge/munge.key ]; then
        mungekey --create --keyfile=/etc/munge/munge.key
        chown munge:munge /etc/munge/munge.key
        chmod 0400 /etc/munge/munge.key
    fi
    install -d -o munge -g munge -m 0755 /run/munge
    pid_alive /run/munge/munged.pid || runuser -u munge -- /usr/sbin/munged
    /usr/sbin/slurmctld
    /usr/sbin/slurmd -N n1
    /usr/sbin/slurmd -N n2
    local waited=0
    until [ "$(sinfo -h -N -o '%N %t' 2>/dev/null | sort | tr '\n' ' ')" = "n1 idle n2 idle " ]; do
        sleep 0.25
        waited=$((waited + 1))
        if [ "$waited" -gt 240 ]; then
            echo "slurm.sh: the nodes did not become idle within 60 s:" >&2
            sinfo -N >&2 || true
            tail -20 /var/log/slurm/slurmctld.log >&2 || true
            exit 1
        fi
    done
    echo "slurm.sh: cluster up: $(sinfo -h -N -o '%N:%t:%c' | tr '\n' ' ')"
}

stop() {
    local pids=()
    for f in /run/slurmd.n1.pid /run/slurmd.n2.pid /run/slurmctld.pid; do
        pid_alive "$f" && pids+=("$(cat "$f")")
    done
    if [ ${#pids[@]} -gt 0 ]; then
        kill -TERM "${pids[@]}" 2>/dev/null || true
        for _ in $(seq 1 100); do
            local alive=0
            for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
            [ $alive = 0 ] && break
            sleep 0.1
        done
    fi
    if pid_alive /run/munge/munged.pid; then
        kill -TERM "$(cat /run/munge/munged.pid)" 2>/dev/null || true
    fi
    # empty cgroup dirs the plugins leave behind, deepest first
    for d in /sys/fs/cgroup/*/slurm*; do
        [ -d "$d" ] && find "$d" -depth -type d -exec rmdir {} \; 2>/dev/null
    done
    true
    [ "${1:-}" = quiet ] || echo "slurm.sh: stopped"
}

case "${1:-}" in
    start) start ;;
    stop) stop ;;
    status) sinfo -N ;;
    *) echo "usage: $0 start|stop|status" >&2; exit 2 ;;
esac
