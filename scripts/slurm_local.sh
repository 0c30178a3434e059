#!/usr/bin/env bash
# A single-node Slurm on this machine, for tests of `rsslam sweep --backend
# slurm`: a private munged and a slurmctld + slurmd on the loopback address,
# all state, spool, sockets and logs in one folder. /etc/slurm and any system
# munged or Slurm are left alone; callers point the Slurm commands at this
# cluster with SLURM_CONF.
#
#   scripts/slurm_local.sh start [USER_PID]   install (as root, when missing), start if
#                                              not running, wait until the node is idle;
#                                              prints SLURM_CONF=PATH
#   scripts/slurm_local.sh stop [USER_PID]    forget USER_PID; stop the daemons once no
#                                              live user is left
#   scripts/slurm_local.sh status             exit 0 when the cluster answers
#
# start is idempotent and safe to run concurrently (a lock serialises callers).
# Each caller registers a pid (default: the parent's), and stop only stops the
# daemons when no registered process is alive, so parallel tests share one
# cluster. Exit status 77: Slurm cannot be started here (not root, packages
# absent and not installable); the message says why.
#
#   RSSLAM_SLURM_DIR   state folder (default /tmp/rsslam-slurm)
#   RSSLAM_SLURM_PORT  slurmctld port; slurmd uses the next one (default 16817)
set -uo pipefail

DIR=${RSSLAM_SLURM_DIR:-/tmp/rsslam-slurm}
PORT=${RSSLAM_SLURM_PORT:-16817}
CONF=$DIR/slurm.conf
SOCKET=$DIR/munge/munge.socket.2
PACKAGES=(slurm-wlm munge)
SKIP=77

say() { echo "slurm_local: $*" >&2; }
skip() { say "$*"; exit "$SKIP"; }

alive() { [[ -n "${1:-}" ]] && kill -0 "$1" 2>/dev/null; }
pid_of() { [[ -s "$1" ]] && tr -dc 0-9 <"$1"; }

installed() {
  local p
  for p in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || return 1
  done
  command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v munged >/dev/null
}

install_packages() {
  installed && return 0
  [[ $(id -u) -eq 0 ]] || skip "Slurm is not installed and installing it needs root (apt-get install ${PACKAGES[*]})"
  command -v apt-get >/dev/null || skip "Slurm is not installed and there is no apt-get"
  say "installing ${PACKAGES[*]}"
  # The packages' postinst scripts try to start the system services; in a
  # container without an init they are refused, which is what we want.
  if ! { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
      -o DPkg::Lock::Timeout=300 --no-install-recommends "${PACKAGES[@]}"; } >"$DIR.install.log" 2>&1; then
    tail -5 "$DIR.install.log" >&2
    skip "apt-get install ${PACKAGES[*]} failed (log: $DIR.install.log)"
  fi
  installed || skip "${PACKAGES[*]} installed but slurmctld / slurmd / munged not found"
}

responds() { SLURM_CONF=$CONF timeout 10 sinfo -h -o %T >/dev/null 2>&1; }

node_state() { SLURM_CONF=$CONF timeout 10 sinfo -h -N -o %T 2>/dev/null | head -1; }

write_config() {
  local node cpus boards sockets cores threads memory
  node=$(hostname -s)
  # The node as slurmd sees it; Slurm drains a node that claims more.
  read -r cpus boards sockets cores threads memory < <(slurmd -C | sed -n 's/^NodeName=[^ ]* //p' |
    sed 's/CPUs=\([0-9]*\) Boards=\([0-9]*\) SocketsPerBoard=\([0-9]*\) CoresPerSocket=\([0-9]*\) ThreadsPerCore=\([0-9]*\) RealMemory=\([0-9]*\).*/\1 \2 \3 \4 \5 \6/')
  [[ -n "$memory" ]] || { say "cannot read the node's hardware from slurmd -C"; exit 1; }
  cat >"$CONF.tmp" <<EOF
# Written by scripts/slurm_local.sh: a single-node cluster for tests.
ClusterName=rsslam-local
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$PORT
SlurmdPort=$((PORT + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$SOCKET
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/slurmctld.log
SlurmdLogFile=$DIR/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
PlugStackConfig=$DIR/plugstack.conf
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
MpiDefault=none
SwitchType=switch/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
ReturnToService=2
KillWait=5
MinJobAge=300
MaxArraySize=1001
InactiveLimit=0
SlurmdTimeout=60
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus Boards=$boards SocketsPerBoard=$sockets CoresPerSocket=$cores ThreadsPerCore=$threads RealMemory=$memory State=UNKNOWN
PartitionName=local Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
  : >"$DIR/plugstack.conf"
  mv "$CONF.tmp" "$CONF"
}

start_munge() {
  alive "$(pid_of "$DIR/munge/munged.pid")" && return 0
  mkdir -p "$DIR/munge"
  chmod 700 "$DIR/munge"
  if [[ ! -s "$DIR/munge/munge.key" ]]; then
    # A key of our own: this cluster trusts no one else's credentials.
    dd if=/dev/urandom of="$DIR/munge/munge.key" bs=1024 count=1 status=none
    chmod 400 "$DIR/munge/munge.key"
  fi
  rm -f "$SOCKET"
  munged --force --socket="$SOCKET" --key-file="$DIR/munge/munge.key" \
    --pid-file="$DIR/munge/munged.pid" --log-file="$DIR/munge/munged.log" \
    --seed-file="$DIR/munge/munged.seed" 2>>"$DIR/munge/munged.log" 9>&- ||
    { tail -5 "$DIR/munge/munged.log" >&2; say "munged did not start"; exit 1; }
  local i
  for ((i = 0; i < 50; ++i)); do [[ -S "$SOCKET" ]] && return 0; sleep 0.1; done
  say "munged did not open $SOCKET"; exit 1
}

start_daemons() {
  mkdir -p "$DIR/state" "$DIR/spool"
  write_config
  start_munge
  export SLURM_CONF=$CONF
  if ! alive "$(pid_of "$DIR/slurmctld.pid")"; then
    slurmctld -c -i -f "$CONF" 2>>"$DIR/slurmctld.log" 9>&- ||
      { tail -5 "$DIR/slurmctld.log" >&2; say "slurmctld did not start"; exit 1; }
  fi
  if ! alive "$(pid_of "$DIR/slurmd.pid")"; then
    slurmd -N "$(hostname -s)" -f "$CONF" 2>>"$DIR/slurmd.log" 9>&- ||
      { tail -5 "$DIR/slurmd.log" >&2; say "slurmd did not start"; exit 1; }
  fi
  touch "$DIR/started"
}

wait_idle() {
  local i state
  for ((i = 0; i < 120; ++i)); do
    state=$(node_state)
    case "$state" in
      idle* | mixed* | allocated*) return 0 ;;
      down* | drain*)
        # A node restarted with the same name comes back on its own
        # (ReturnToService=2); one drained for a reason needs a resume.
        SLURM_CONF=$CONF scontrol update NodeName="$(hostname -s)" State=RESUME >/dev/null 2>&1 ;;
    esac
    sleep 0.5
  done
  say "the node did not become idle (state: ${state:-none}); logs in $DIR"
  tail -5 "$DIR/slurmctld.log" "$DIR/slurmd.log" >&2
  exit 1
}

# A process's start time (clock ticks since boot): with the pid, it names
# one process even after the pid is reused.
started_at() { [[ -r "/proc/$1/stat" ]] && sed 's/.*) //' "/proc/$1/stat" | cut -d' ' -f20; }

register() {
  mkdir -p "$DIR/users"
  started_at "$1" >"$DIR/users/$1"
}

live_users() {
  local f pid n=0
  for f in "$DIR"/users/*; do
    [[ -e "$f" ]] || continue
    pid=$(basename "$f")
    if alive "$pid" && [[ "$(started_at "$pid")" == "$(cat "$f")" ]]; then
      n=$((n + 1))
    else
      rm -f "$f"
    fi
  done
  echo "$n"
}

stop_daemons() {
  local name pid i
  for name in slurmd.pid slurmctld.pid munge/munged.pid; do
    pid=$(pid_of "$DIR/$name")
    alive "$pid" || continue
    kill "$pid" 2>/dev/null
    for ((i = 0; i < 100; ++i)); do alive "$pid" || break; sleep 0.1; done
    alive "$pid" && kill -9 "$pid" 2>/dev/null
  done
  rm -f "$DIR/started"
}

# One caller at a time. The daemons must not inherit the lock's descriptor
# (they are started with 9>&-), or it would stay held for their lifetime.
locked() {
  mkdir -p "$(dirname "$DIR")"
  exec 9>"$DIR.lock"
  flock -w 300 9 || { say "$DIR.lock is held by another caller for 5 minutes"; exit 1; }
}

cmd=${1:-}
user=${2:-$PPID}
case "$cmd" in
  start)
    if [[ $(id -u) -ne 0 ]]; then
      skip "starting slurmctld and slurmd needs root (slurmd runs jobs as their users)"
    fi
    mkdir -p "$DIR"
    locked
    install_packages
    register "$user"
    if ! responds || ! alive "$(pid_of "$DIR/slurmd.pid")"; then start_daemons; fi
    wait_idle
    echo "SLURM_CONF=$CONF"
    ;;
  stop)
    [[ -d "$DIR" ]] || exit 0
    locked
    rm -f "$DIR/users/$user"
    if [[ $(live_users) -eq 0 && -e "$DIR/started" ]]; then stop_daemons; fi
    ;;
  status)
    responds
    ;;
  *)
    echo "usage: $0 start [USER_PID] | stop [USER_PID] | status" >&2
    exit 2
    ;;
esac
