#!/usr/bin/env bash
# Run every bench/*.py in the project's ROS environment (sorted; stops at the first failure),
# or one: scripts/run_bench.sh bench/<name>.py [arguments].
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
source "$ROOT/scripts/env.sh"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( RANDOM % 100 + 1 ))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
shopt -s nullglob
if [[ "${1:-}" == *.py ]]; then     # one bench: scripts/run_bench.sh bench/<name>.py [its arguments]
    b="$1"; shift
    echo "=== $b"
    exec python "$b" "$@"
fi
benches=("$ROOT"/bench/*.py)
if (( ${#benches[@]} == 0 )); then
    echo "run_bench: no bench/*.py yet"
    exit 0
fi
for b in "${benches[@]}"; do
    echo "=== ${b#"$ROOT"/}"
    python "$b" "$@"
done
