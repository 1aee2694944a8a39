# shellcheck shell=bash
# Source me (bash):  source scripts/env.sh
# Puts the project's ROS 2 environment in the current shell: the venv (.venv, the ROS
# underlay: AMENT_PREFIX_PATH/CMAKE_PREFIX_PATH) and colcon's install/setup.bash (hb_*
# Python modules, hb_msgs typesupport libraries, ament index). Safe under `set -euo pipefail`.
# Run scripts/setup.sh (or `make setup`) first.
if [[ "${BASH_SOURCE[0]}" == "$0" ]]; then
    echo "scripts/env.sh must be sourced, not executed: source scripts/env.sh" >&2
    exit 2
fi
_hb_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_hb_venv="$_hb_root/.venv"
if [[ ! -f "$_hb_venv/bin/activate" || ! -f "$_hb_root/install/setup.bash" ]]; then
    echo "scripts/env.sh: no .venv or install/ in $_hb_root; run scripts/setup.sh first" >&2
    unset _hb_root _hb_venv
    return 1
fi
# colcon's setup files and venv's activate use unset variables: relax -u/-e while sourcing
_hb_opts="$-"
set +eu
export AMENT_PREFIX_PATH="$_hb_venv"
export CMAKE_PREFIX_PATH="$_hb_venv"
unset COLCON_PREFIX_PATH
VIRTUAL_ENV_DISABLE_PROMPT="${VIRTUAL_ENV_DISABLE_PROMPT:-1}" source "$_hb_venv/bin/activate"
source "$_hb_root/install/setup.bash"
[[ "$_hb_opts" == *u* ]] && set -u
[[ "$_hb_opts" == *e* ]] && set -e
export HB_ROOT="$_hb_root"
# The cores multiply small matrices: OpenBLAS worker threads only fight the node processes
# for the cores (the 60 s valve fit takes 1.6-2.7 s with them on 2 cores, 0.2-0.3 s without).
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
unset _hb_root _hb_venv _hb_opts
true
