#!/usr/bin/env bash
# Run the whole test suite (tests/ and src/*/test) in the project's ROS environment.
# Extra arguments go to pytest. Exit status is pytest's.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
source "$ROOT/scripts/env.sh"
# own DDS domain per session, discovery on this host only (see shared/ROS2_ON_PIP.md)
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( RANDOM % 100 + 1 ))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
echo "run_tests: ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"
exec python -m pytest tests src -q "$@"
