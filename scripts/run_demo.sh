#!/usr/bin/env bash
# Run the step-load demo (hb_experiments.step_load) in the project's ROS environment.
# Arguments go to the demo. Without ROS_DOMAIN_ID the demo leases a free DDS domain and prints it.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
source "$ROOT/scripts/env.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
exec python -m hb_experiments.step_load "$@"
