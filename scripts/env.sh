# shellcheck shell=bash
# Environment for working in this repository: its virtual environment, its
# ament prefix and ROS 2 defaults that keep DDS traffic on this host.
#
# Source it from bash or zsh:  . scripts/env.sh
#
# ROS_AUTOMATIC_DISCOVERY_RANGE, FASTRTPS_DEFAULT_PROFILES_FILE and
# ROS_DOMAIN_ID keep a value you set before sourcing; everything else is
# overwritten.

if [ -n "${BASH_VERSION:-}" ]; then
    _fes_sim_env_file=${BASH_SOURCE[0]}
elif [ -n "${ZSH_VERSION:-}" ]; then
    eval '_fes_sim_env_file=${(%):-%x}'
else
    echo 'scripts/env.sh: source this file from bash or zsh' >&2
    return 1
fi
_fes_sim_root=$(cd "$(dirname "$_fes_sim_env_file")/.." && pwd)

export VIRTUAL_ENV="$_fes_sim_root/.venv"
case ":$PATH:" in
    *":$VIRTUAL_ENV/bin:"*) ;;
    *) export PATH="$VIRTUAL_ENV/bin:$PATH" ;;
esac
# The ROS wheels install their ament prefix into the virtual environment.
export AMENT_PREFIX_PATH="$VIRTUAL_ENV"
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp

# Loopback-only DDS unless the caller chose otherwise: the machines this runs on
# must send nothing off the loopback interface.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$_fes_sim_root/config/fastdds_localhost.xml}"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"

unset _fes_sim_env_file _fes_sim_root
hash -r 2>/dev/null || true
