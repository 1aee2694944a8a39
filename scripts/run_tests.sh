#!/usr/bin/env bash
# Run the whole test suite (tests/ and src/*/test) in the project's ROS environment.
# Extra arguments go to pytest; test paths among them run alone. Exit status is pytest's.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
source "$ROOT/scripts/env.sh"
# discovery on this host only (see shared/ROS2_ON_PIP.md). The DDS domain: ROS_DOMAIN_ID if set, else
# the session leases a free one of its own (conftest.py prints which).
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
echo "run_tests: ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-(leased)} ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"
# test paths given (tests/test_foo.py, src/hb_plant, a::node id): only those; else the whole suite
paths=(tests src)
for arg in "$@"; do
    if [[ "$arg" != -* && -e "${arg%%::*}" ]]; then paths=(); break; fi
done
exec python -m pytest "${paths[@]}" -q "$@"
