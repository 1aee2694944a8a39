#!/usr/bin/env bash
# Set up the project: venv (.venv) with the pinned ROS 2 Kilted wheels, the CMake
# path fix-up for those wheels, and a colcon build of everything under src/.
# Idempotent and quick on a second run: pip runs only when requirements.txt changed,
# colcon only when a file under src/ (tracked or not) or requirements.txt changed.
# Environment: PYTHON (interpreter for a new venv, default python3),
#              HB_FORCE_BUILD=1 (build even when nothing changed).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
REQ="$ROOT/requirements.txt"
cd "$ROOT"

log() { echo "setup: $*"; }

# 1. venv -----------------------------------------------------------------------
if ! "$VENV/bin/python" -c 'pass' 2>/dev/null; then
    log "creating venv $VENV"
    rm -rf "$VENV"
    "${PYTHON:-python3}" -m venv "$VENV"
fi
PY="$VENV/bin/python"

# 2. requirements (stamp = hash of requirements.txt + interpreter version) ------
req_hash="$( { cat "$REQ"; "$PY" -VV; } | sha256sum | cut -d' ' -f1)"
req_stamp="$VENV/.hb-requirements.sha256"
if [[ "$(cat "$req_stamp" 2>/dev/null || true)" != "$req_hash" ]]; then
    log "installing requirements.txt into .venv"
    rm -f "$req_stamp"
    # pip first (its own pin), so the pinned pip resolves the rest. The filter drops this
    # machine's pip-config noise ("Location 'file:///opt/pypi/simple/X/' is ignored").
    pip_q() {
        "$PY" -m pip install -q --disable-pip-version-check "$@" 2>&1 \
            | { grep -v "^WARNING: Location 'file:.*' is ignored: it is neither a file nor a directory" || true; }
        return "${PIPESTATUS[0]}"
    }
    pip_q "$(grep -E '^pip==' "$REQ")"
    pip_q -r "$REQ"
    echo "$req_hash" > "$req_stamp"
else
    log "requirements unchanged"
fi

# 3. CMake path fix-up for the wheels (idempotent, cheap) ----------------------
"$PY" "$ROOT/scripts/fix_wheel_cmake_paths.py" "$VENV"

# 4. colcon build -----------------------------------------------------------------
# Hash of every file under src/ (path + content, __pycache__ and *.pyc excluded),
# plus requirements.txt and this script.
src_hash() {
    {
        (cd "$ROOT" && find src -type d -name __pycache__ -prune -o -type f ! -name '*.pyc' -print0 \
            | LC_ALL=C sort -z | xargs -0r sha256sum)
        echo "$req_hash"
        sha256sum "$ROOT/scripts/setup.sh"
    } | sha256sum | cut -d' ' -f1
}
build_stamp="$ROOT/build/.hb-build.sha256"
mkdir -p "$ROOT/src"
want="$(src_hash)"
if [[ "${HB_FORCE_BUILD:-0}" != 1 && -f "$ROOT/install/setup.bash" \
      && "$(cat "$build_stamp" 2>/dev/null || true)" == "$want" ]]; then
    log "src/ unchanged since last build, colcon build skipped"
    exit 0
fi

log "colcon build"
rm -f "$build_stamp"
start=$SECONDS
set +e
(
    export AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV" VIRTUAL_ENV="$VENV"
    export PATH="$VENV/bin:$PATH"
    unset COLCON_PREFIX_PATH PYTHONPATH
    exec "$VENV/bin/colcon" --log-base "$ROOT/log" build \
        --base-paths "$ROOT/src" \
        --build-base "$ROOT/build" --install-base "$ROOT/install" \
        --event-handlers console_direct- console_stderr- console_package_list- \
                         desktop_notification- status- terminal_title- \
        --cmake-args -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$PY" -DPYTHON_EXECUTABLE="$PY" \
        --no-warn-unused-cli
)
rc=$?
set -e
if [[ $rc -ne 0 ]]; then
    echo "setup: colcon build FAILED (exit $rc); output of the failed package(s):" >&2
    # colcon marks each failed job in its event log; show those packages' full logs
    # events.log lines look like: [15.29] (hb_msgs) JobEnded: {'identifier': 'hb_msgs', 'rc': 0}
    failed="$(grep -h 'JobEnded: ' "$ROOT/log/latest_build/events.log" 2>/dev/null \
                 | grep -v "'rc': 0}" | sed -n "s/.*'identifier': '\([^']*\)'.*/\1/p" | sort -u || true)"
    [[ -n "$failed" ]] || failed="$(ls "$ROOT/log/latest_build" 2>/dev/null | grep -v '\.log$' || true)"
    for pkg in $failed; do
        f="$ROOT/log/latest_build/$pkg/stdout_stderr.log"
        [[ -f "$f" ]] || continue
        echo "----- $pkg: $f (last 120 lines) -----" >&2
        tail -n 120 "$f" >&2
    done
    exit "$rc"
fi
mkdir -p "$ROOT/build"
echo "$want" > "$build_stamp"
log "colcon build done in $((SECONDS - start)) s"
