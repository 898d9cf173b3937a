#!/usr/bin/env bash
# One-command setup: a Python venv with the pinned ROS 2 Jazzy wheels and tools, then a colcon
# build of ros_ws. Idempotent: each step is skipped when its inputs have not changed since it
# last succeeded, so a second run with nothing changed takes a few seconds.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
venv="$root/.venv"
python=${PYTHON:-python3}

log() { printf '[setup] %s\n' "$*"; }

req_hash=$(cat requirements.txt constraints.txt | sha256sum | cut -d' ' -f1)
if [ ! -x "$venv/bin/python" ]; then
  log "creating $venv with $($python --version 2>&1)"
  "$python" -m venv "$venv"
fi
if [ "$(cat "$venv/.requirements.sha256" 2>/dev/null)" != "$req_hash" ]; then
  log "installing pinned requirements (requirements.txt, constraints.txt)"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "pip==26.3" "setuptools==65.5.0"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
    -r requirements.txt -c constraints.txt
  echo "$req_hash" > "$venv/.requirements.sha256"
else
  log "venv up to date"
fi

# Rebuild the workspace only when a file under ros_ws/src changed (or appeared, or went away).
src_hash=$(cd ros_ws/src && find . -type f ! -path '*/__pycache__/*' ! -name '*.pyc' -printf '%p %s %T@\n' \
  | LC_ALL=C sort | sha256sum | cut -d' ' -f1)
stamp="$root/ros_ws/install/.src.sha256"
if [ "$(cat "$stamp" 2>/dev/null)" != "$src_hash" ] || [ ! -f ros_ws/install/setup.bash ]; then
  log "colcon build (ros_ws)"
  (
    # shellcheck disable=SC1091
    source "$venv/bin/activate"
    cd ros_ws
    colcon --log-base log build --base-paths src --event-handlers console_cohesion- summary+ \
      >build.log 2>&1 || { tail -n 40 build.log; exit 1; }
    rm -f build.log
    set +u
    # shellcheck disable=SC1091
    source install/setup.bash
    python "$root/scripts/compile_kernels.py"
  )
  echo "$src_hash" > "$stamp"
else
  log "workspace build up to date"
fi

# Headless Chromium (Debian's package) for tests/test_report_html.py, which opens report.html
# offline; that test skips without it, so a failed install is a warning, not an error.
if ! command -v chromium >/dev/null 2>&1; then
  apt_log=$(mktemp)
  log "installing chromium (apt-get) for the report.html browser test"
  if command -v apt-get >/dev/null 2>&1 && { apt-get update -qq \
      && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; } >"$apt_log" 2>&1; then
    log "chromium: $(chromium --version 2>/dev/null || echo installed)"
  else
    tail -n 5 "$apt_log" | sed 's/^/[setup]   /'
    log "chromium not installed: tests/test_report_html.py skips its browser checks"
  fi
  rm -f "$apt_log"
fi
