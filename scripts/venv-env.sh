#!/usr/bin/env bash
# Environment for running things from the project's .venv (ROS 2 Jazzy wheels, CPython 3.12).
#
#   source scripts/venv-env.sh            # export the variables into the current shell
#   scripts/venv-env.sh CMD [ARGS...]     # run CMD with them
#
# What it sets, and why:
# - LD_LIBRARY_PATH: the venv's lib/ (rcl, rmw, message type supports, spejbl_gait_msgs) and
#   the site-packages/ros_*.libs folders of the ROS wheels. The wheel ros-wheels-bootstrapper
#   does the same by re-executing every interpreter start from a .pth hook; setting it here
#   (with its guard _ROS_WHEELS_BOOTSTRAP_COMPLETE=1) avoids that second start and keeps child
#   processes (colcon, cmake, subprocesses in tests) consistent.
# - AMENT_PREFIX_PATH / CMAKE_PREFIX_PATH: the venv is the ROS underlay (ament index, CMake
#   configs of the ROS packages); ament_index_python raises when AMENT_PREFIX_PATH is unset.
# - ROS isolation defaults (only when not already set): discovery limited to this host and a
#   fixed domain id, so tests and local runs do not talk to other DDS participants.
# VENV may be set to use another venv than <repo>/.venv.

_spejbl_env_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_spejbl_venv="${VENV:-$_spejbl_env_root/.venv}"
_spejbl_venv="$(cd "$_spejbl_venv" 2>/dev/null && pwd || echo "$_spejbl_venv")"

_spejbl_prepend() {  # _spejbl_prepend VAR DIR: put DIR first in the colon list VAR, once
    local var="$1" dir="$2" cur
    cur="${!var-}"
    case ":$cur:" in
        *":$dir:"*) ;;
        *) export "$var=$dir${cur:+:$cur}" ;;
    esac
}

if [[ -x "$_spejbl_venv/bin/python" ]]; then
    for _spejbl_d in "$_spejbl_venv"/lib/python3.12/site-packages/ros_*.libs; do
        if [[ -d "$_spejbl_d" ]]; then _spejbl_prepend LD_LIBRARY_PATH "$_spejbl_d"; fi
    done
    _spejbl_prepend LD_LIBRARY_PATH "$_spejbl_venv/lib"
    export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
    _spejbl_prepend AMENT_PREFIX_PATH "$_spejbl_venv"
    _spejbl_prepend CMAKE_PREFIX_PATH "$_spejbl_venv"
    _spejbl_prepend PATH "$_spejbl_venv/bin"
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
unset _spejbl_env_root _spejbl_venv _spejbl_d
unset -f _spejbl_prepend

# Executed rather than sourced: run the given command in this environment.
if [[ "${BASH_SOURCE[0]}" == "$0" ]]; then
    if [[ $# -eq 0 ]]; then
        echo "usage: source ${0##*/}  |  ${0##*/} CMD [ARGS...]" >&2
        exit 2
    fi
    exec "$@"
fi
