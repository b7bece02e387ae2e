#!/usr/bin/env bash
# A single-node SLURM cluster on this machine (localhost only), to run `pacerplus run --profile slurm`
# for real without a cluster: Debian's slurm-wlm + munge, one node "localhost" with this machine's
# CPUs and memory, one partition "local", no accounting database.
#
#   scripts/slurm_local.sh start    install (apt-get, once) and start munged, slurmctld, slurmd
#   scripts/slurm_local.sh stop     stop the daemons this script started
#   scripts/slurm_local.sh status   exit 0 when the node takes jobs
#
# Root only. Idempotent: `start` skips what is installed or running. It writes /etc/slurm/slurm.conf
# (where the SLURM commands look) and refuses to replace one it did not write. State and logs go to
# $SLURM_LOCAL_DIR (default /var/lib/pacerplus-slurm).
# Accounting: AccountingStorageType=accounting_storage/none. snakemake-executor-plugin-slurm then
# submits without an account (its sacct guess fails; a warning) and queries job states with sacct,
# which without slurmdbd reads them from slurmctld: finished jobs stay there MinJobAge seconds.
set -euo pipefail

STATE="${SLURM_LOCAL_DIR:-/var/lib/pacerplus-slurm}"
CONF=/etc/slurm/slurm.conf
MARK="# written by pacerplus scripts/slurm_local.sh"
NODE=localhost
PARTITION=local

die() { echo "slurm_local: $*" >&2; exit 1; }

install_packages() {
  local missing=()
  for pkg in slurm-wlm munge; do dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg"); done
  [ "${#missing[@]}" -eq 0 ] && return 0
  command -v apt-get >/dev/null || die "apt-get not found: install ${missing[*]} yourself"
  echo "slurm_local: installing ${missing[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
}

write_conf() {
  if [ -e "$CONF" ] && ! grep -qF "$MARK" "$CONF"; then
    die "$CONF exists and was not written by this script; not replacing it"
  fi
  local cpus mem
  cpus=$(nproc)
  # slurmd drains a node that claims more memory than it has: take slurmd's own measure.
  mem=$(slurmd -C | sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p')
  [ -n "$mem" ] || die "slurmd -C did not report RealMemory"
  mkdir -p "$STATE/ctld" "$STATE/d" "$(dirname "$CONF")"
  cat > "$CONF.new" <<EOF
$MARK
ClusterName=pacerplus-local
SlurmctldHost=localhost
SlurmUser=root
AuthType=auth/munge
StateSaveLocation=$STATE/ctld
SlurmdSpoolDir=$STATE/d
SlurmctldPidFile=$STATE/slurmctld.pid
SlurmdPidFile=$STATE/slurmd.pid
SlurmctldLogFile=$STATE/slurmctld.log
SlurmdLogFile=$STATE/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/linux
JobCompType=jobcomp/none
# finished jobs stay visible to sacct/squeue (no accounting database) for 10 min
MinJobAge=600
ReturnToService=2
NodeName=$NODE NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=$PARTITION Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
EOF
  if [ -e "$CONF" ] && cmp -s "$CONF" "$CONF.new"; then rm "$CONF.new"; else mv "$CONF.new" "$CONF"; fi
}

pid_running() {  # pid_running PIDFILE
  [ -s "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null
}

start_munge() {
  [ -s /etc/munge/munge.key ] || { mungekey --create --keyfile /etc/munge/munge.key; chown munge:munge /etc/munge/munge.key; chmod 400 /etc/munge/munge.key; }
  mkdir -p /run/munge /var/log/munge /var/lib/munge
  chown munge:munge /run/munge /var/log/munge /var/lib/munge
  pid_running /run/munge/munged.pid && return 0
  runuser -u munge -- /usr/sbin/munged
  munge -n | unmunge >/dev/null || die "munge does not work (see /var/log/munge/munged.log)"
}

node_state() { sinfo -h -n "$NODE" -o %T 2>/dev/null | head -1; }

start() {
  [ "$(id -u)" -eq 0 ] || die "run as root (installs packages and starts daemons)"
  install_packages
  write_conf
  start_munge
  pid_running "$STATE/slurmctld.pid" || slurmctld
  pid_running "$STATE/slurmd.pid" || slurmd -N "$NODE"
  local state=""
  for _ in $(seq 60); do
    state=$(node_state)
    case "$state" in
      idle*|mix*|alloc*) echo "slurm_local: node $NODE $state, partition $PARTITION ($(sinfo --version))"; return 0 ;;
      down*|drain*) scontrol update nodename="$NODE" state=resume 2>/dev/null || true ;;
    esac
    sleep 1
  done
  die "node $NODE not up after 60 s (state '${state}'; see $STATE/slurmctld.log, $STATE/slurmd.log)"
}

stop() {
  [ "$(id -u)" -eq 0 ] || die "run as root"
  local f pid
  for f in "$STATE/slurmd.pid" "$STATE/slurmctld.pid" /run/munge/munged.pid; do
    if pid_running "$f"; then
      pid=$(cat "$f")
      kill "$pid"
      for _ in $(seq 30); do kill -0 "$pid" 2>/dev/null || break; sleep 0.5; done
    fi
  done
  echo "slurm_local: stopped"
}

status() {
  case "$(node_state)" in idle*|mix*|alloc*) return 0 ;; *) return 1 ;; esac
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  status) status ;;
  *) echo "usage: $0 start|stop|status" >&2; exit 2 ;;
esac
