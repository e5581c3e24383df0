#!/usr/bin/env bash
# Loopback-only network namespace for every process that speaks DDS (RustDDS, Fast DDS/rclpy).
# Outside one, both announce discovery on every interface; this workplace's network must not
# see it. Inside, the only interface is lo (up, multicast on, 224.0.0.0/4 routed to it), so
# SPDP multicast and all user traffic stay on 127.0.0.1 of that namespace.
#
# usage:
#   netns.sh [--name NAME] -- CMD [ARGS...]   create NAME (default legdh_<pid>), run CMD in it
#                                             as the calling user, delete NAME afterwards
#                                             (also on INT/TERM/HUP); exits with CMD's code
#   netns.sh --name NAME --create             create and set up NAME, leave it (for tests that
#                                             start several processes in one namespace)
#   netns.sh --name NAME --exec -- CMD ...    run CMD in the existing NAME; NAME is kept
#   netns.sh --name NAME --delete             end what runs in NAME, delete NAME (ok if absent)
#   netns.sh --gc                             delete legdh_<pid> namespaces whose netns.sh died
#   netns.sh --list                           list the legdh_* namespaces
# Several processes in one throwaway namespace, the simple way:
#   netns.sh -- bash -c 'sub & pub; wait'
# Sourced (. launch_scripts/netns.sh) it only defines the functions legdh_netns_create NAME,
# legdh_netns_exec NAME CMD..., legdh_netns_delete NAME and legdh_netns_exists NAME.
#
# On the way out it ends only what it started: CMD (TERM, then KILL after 5 s) and whatever
# is still running inside the namespace it made. Needs root (ip netns) and iproute2, which it
# installs with apt-get if `ip` is missing.

legdh_netns_log() { echo "netns.sh: $*" >&2; }

legdh_netns_need_ip() {
  command -v ip >/dev/null 2>&1 && return 0
  if [ "$(id -u)" -ne 0 ]; then
    legdh_netns_log "iproute2 (ip) is missing and we are not root"; return 1
  fi
  legdh_netns_log "installing iproute2"
  DEBIAN_FRONTEND=noninteractive apt-get update -qq >/dev/null &&
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends iproute2 >/dev/null
}

legdh_netns_check() {
  if [ "$(id -u)" -ne 0 ]; then
    legdh_netns_log "network namespaces need root (ip netns); run as root"; return 1
  fi
  legdh_netns_need_ip
}

legdh_netns_valid_name() {
  [[ "$1" =~ ^[A-Za-z0-9_.-]{1,60}$ ]] || { legdh_netns_log "bad namespace name: '$1'"; return 1; }
}

legdh_netns_exists() {
  ip netns list 2>/dev/null | awk '{print $1}' | grep -qxF -- "$1"
}

# legdh_netns_create NAME: new namespace with lo up, multicast on lo, 224.0.0.0/4 via lo.
legdh_netns_create() {
  local n="$1"
  legdh_netns_check && legdh_netns_valid_name "$n" || return 1
  if legdh_netns_exists "$n"; then
    legdh_netns_log "namespace $n exists already"; return 1
  fi
  ip netns add "$n" || return 1
  if ! { ip netns exec "$n" ip link set lo up &&
         ip netns exec "$n" ip link set lo multicast on &&
         ip netns exec "$n" ip route add 224.0.0.0/4 dev lo; }; then
    legdh_netns_log "setting up $n failed"
    ip netns del "$n" 2>/dev/null
    return 1
  fi
}

# legdh_netns_pids NAME: the processes running inside NAME.
legdh_netns_pids() { ip netns pids "$1" 2>/dev/null || true; }

# legdh_netns_delete NAME: TERM (then KILL after 3 s) what runs in NAME, then delete NAME.
legdh_netns_delete() {
  local n="$1" pids _
  legdh_netns_valid_name "$n" || return 1
  legdh_netns_exists "$n" || return 0
  pids="$(legdh_netns_pids "$n")"
  if [ -n "$pids" ]; then
    # shellcheck disable=SC2086
    kill -TERM $pids 2>/dev/null
    for _ in $(seq 30); do
      pids="$(legdh_netns_pids "$n")"
      [ -z "$pids" ] && break
      sleep 0.1
    done
    # shellcheck disable=SC2086
    [ -n "$pids" ] && kill -KILL $pids 2>/dev/null
  fi
  ip netns del "$n"
}

# legdh_netns_exec NAME CMD...: CMD in NAME, in the foreground (the caller handles signals).
legdh_netns_exec() {
  local n="$1"; shift
  ip netns exec "$n" "$@"
}

# ---------------------------------------------------------------------------------------
# Sourced: functions only.
if [ "${BASH_SOURCE[0]}" != "$0" ]; then
  return 0
fi

set -uo pipefail

usage() { sed -n "2,25p" "$0" | sed "s/^# \{0,1\}//" >&2; exit "${1:-2}"; }

name="" mode=run
while [ $# -gt 0 ]; do
  case "$1" in
    --name) [ $# -ge 2 ] || usage; name="$2"; shift 2 ;;
    --name=*) name="${1#--name=}"; shift ;;
    --create) mode=create; shift ;;
    --delete) mode=delete; shift ;;
    --exec) mode="exec"; shift ;;
    --gc) mode=gc; shift ;;
    --list) mode=list; shift ;;
    -h|--help) usage 0 ;;
    --) shift; break ;;
    *) legdh_netns_log "unknown argument: $1"; usage ;;
  esac
done

legdh_netns_check || exit 1

case "$mode" in
  list)
    ip netns list | awk '{print $1}' | grep '^legdh_' || true
    exit 0 ;;
  gc)
    for n in $(ip netns list | awk '{print $1}' | grep -E '^legdh_[0-9]+(_[0-9]+)?$'); do
      owner="${n#legdh_}"; owner="${owner%%_*}"
      if ! kill -0 "$owner" 2>/dev/null; then
        legdh_netns_log "deleting stale namespace $n"
        legdh_netns_delete "$n"
      fi
    done
    exit 0 ;;
  create)
    [ -n "$name" ] || { legdh_netns_log "--create needs --name NAME"; exit 2; }
    legdh_netns_create "$name" || exit 1
    echo "$name"
    exit 0 ;;
  delete)
    [ -n "$name" ] || { legdh_netns_log "--delete needs --name NAME"; exit 2; }
    legdh_netns_delete "$name"
    exit $? ;;
esac

# run / exec: CMD is required.
[ $# -gt 0 ] || { legdh_netns_log "no command given (netns.sh [--name N] -- CMD ...)"; usage; }

child="" owned=0
# shellcheck disable=SC2317  # cleanup and on_signal run from traps
cleanup() {
  local rc=$? _
  trap - EXIT INT TERM HUP
  if [ -n "$child" ] && kill -0 "$child" 2>/dev/null; then
    kill -TERM "$child" 2>/dev/null
    for _ in $(seq 50); do kill -0 "$child" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$child" 2>/dev/null
    wait "$child" 2>/dev/null
  fi
  if [ "$owned" -eq 1 ]; then
    legdh_netns_delete "$name" || legdh_netns_log "could not delete namespace $name"
  fi
  exit "$rc"
}
# shellcheck disable=SC2317
on_signal() {
  # Asynchronous children of a non-interactive shell ignore SIGINT, so forward TERM.
  legdh_netns_log "got SIG$1: stopping the command and removing namespace $name"
  exit "$2"
}
# Traps first, so a signal that comes while the namespace is being made still removes it.
trap cleanup EXIT
trap 'on_signal INT 130' INT
trap 'on_signal TERM 143' TERM
trap 'on_signal HUP 129' HUP

if [ "$mode" = exec ]; then
  [ -n "$name" ] || { legdh_netns_log "--exec needs --name NAME"; exit 2; }
  legdh_netns_exists "$name" || { legdh_netns_log "no namespace $name"; exit 1; }
else
  if [ -z "$name" ]; then
    name="legdh_$$"
    legdh_netns_exists "$name" && name="legdh_$$_$RANDOM"
  fi
  legdh_netns_valid_name "$name" || exit 2
  if legdh_netns_exists "$name"; then
    legdh_netns_log "namespace $name exists already (use --exec to run in it)"; exit 1
  fi
  owned=1   # from here on the namespace is ours to delete, even half made
  legdh_netns_create "$name" || exit 1
fi

# In the background so the traps run while it runs; stdin passed on explicitly (a
# background command would otherwise read /dev/null). `ip netns exec` execs CMD in place,
# so $child is CMD's own pid.
ip netns exec "$name" "$@" <&0 &
child=$!
wait "$child"
rc=$?
child=""
exit "$rc"
