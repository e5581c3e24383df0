# shellcheck shell=bash
# Source me (bash):   . launch_scripts/env.sh
# Activates .venv/ and sets the ROS 2 (Kilted, PyPI wheels) environment for rclpy and
# leg_msgs, as installed by launch_scripts/setup_ros.sh. Works from any directory; silent
# on success; sourcing it twice adds nothing twice. It does not isolate the network: run
# every process that speaks DDS under launch_scripts/netns.sh.

_legdh_env() {
  local root venv inst sp
  root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)" || return 1
  venv="$root/.venv"
  inst="$venv/leg_msgs_install"
  if [ ! -x "$venv/bin/python" ] || [ ! -d "$inst/share/leg_msgs" ]; then
    echo "env.sh: ROS environment not installed: run $root/launch_scripts/setup_ros.sh" >&2
    return 1
  fi

  # _legdh_prepend VAR DIR: puts DIR first in the colon list VAR, once.
  _legdh_prepend() {
    local var="$1" dir="$2" cur
    cur=":${!var:-}:"
    cur="${cur//:$dir:/:}"
    cur="${cur#:}"; cur="${cur%:}"
    printf -v "$var" '%s' "$dir${cur:+:$cur}"
    export "${var?}"
  }

  # The venv, by hand rather than bin/activate (which would also change PS1).
  export VIRTUAL_ENV="$venv"
  _legdh_prepend PATH "$venv/bin"
  unset PYTHONHOME

  # The wheels install as an ament prefix at the venv root ($venv/share, lib, include).
  _legdh_prepend AMENT_PREFIX_PATH "$venv"
  _legdh_prepend AMENT_PREFIX_PATH "$inst"
  _legdh_prepend CMAKE_PREFIX_PATH "$venv"
  _legdh_prepend CMAKE_PREFIX_PATH "$inst"
  _legdh_prepend LD_LIBRARY_PATH "$venv/lib"
  _legdh_prepend LD_LIBRARY_PATH "$inst/lib"
  for sp in "$inst"/lib/python3.*/site-packages; do
    [ -d "$sp" ] && _legdh_prepend PYTHONPATH "$sp"
  done

  export ROS_VERSION=2
  export ROS_DISTRO=kilted
  export ROS_PYTHON_VERSION=3
  export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
  export FASTDDS_DEFAULT_PROFILES_FILE="$root/tests/harness/fastdds_profile.xml"
  export LEGDH_ROOT="$root"
  unset -f _legdh_prepend
}
if _legdh_env; then
  unset -f _legdh_env
else
  unset -f _legdh_env
  # shellcheck disable=SC2317  # return when sourced; exit if run by mistake
  return 1 2>/dev/null || exit 1
fi
