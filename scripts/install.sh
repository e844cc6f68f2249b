#!/usr/bin/env bash
# Install vinerow into .venv/ in this checkout.
#   scripts/install.sh           the package and its runtime dependencies
#   scripts/install.sh --test    also test tools, and Debian's ROS 1 packages (apt-get) for the node tests
#   scripts/install.sh --ros     Debian's ROS 1 packages only in addition (to run the ROS nodes)
# Safe to run again: it reuses .venv/ when its interpreter still works.
set -euo pipefail
cd "$(dirname "$0")/.."

want_test=0; want_ros=0
for arg in "$@"; do
  case "$arg" in
    --test) want_test=1; want_ros=1 ;;
    --ros) want_ros=1 ;;
    -h|--help) sed -n '2,6p' "$0"; exit 0 ;;
    *) echo "install.sh: unknown option $arg" >&2; exit 2 ;;
  esac
done

say() { printf '[install] %s\n' "$*"; }
as_root() { if [ "$(id -u)" = 0 ]; then "$@"; elif command -v sudo >/dev/null; then sudo "$@"; else echo "install.sh: need root for: $*" >&2; exit 1; fi; }

debian=""
[ -f /etc/debian_version ] && debian=$(cut -d. -f1 /etc/debian_version)
say "system: Debian ${debian:-none} ($(uname -m))"

apt_updated=0
apt_install() {
  command -v apt-get >/dev/null || { echo "install.sh: apt-get not found; install these yourself: $*" >&2; return 1; }
  if [ "$apt_updated" = 0 ]; then as_root apt-get update -q >/dev/null; apt_updated=1; fi
  DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -q --no-install-recommends "$@" >/dev/null
}

# The interpreter: Debian's own python3 (so a venv with --system-site-packages sees Debian's rospy,
# which is built for exactly that interpreter), if it is 3.11 or newer; otherwise python3 on PATH.
py_ok() { "$1" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)' 2>/dev/null; }
PY=""
for cand in /usr/bin/python3 "$(command -v python3 || true)"; do
  if [ -n "$cand" ] && [ -x "$cand" ] && py_ok "$cand"; then PY=$cand; break; fi
done
[ -n "$PY" ] || { echo "install.sh: need Python >= 3.11 (found none)" >&2; exit 1; }
say "python: $PY ($("$PY" -c 'import platform; print(platform.python_version())'))"

if [ "$want_ros" = 1 ]; then
  if [ "$PY" = /usr/bin/python3 ] && [ -n "$debian" ]; then
    say "Debian ROS 1 packages (apt-get)"
    apt_install ros-core python3-rospy python3-std-msgs python3-sensor-msgs python3-geometry-msgs \
      python3-nav-msgs python3-tf2-ros python3-rosbag python3-rostopic python3-venv ros-robot-state-publisher \
      || say "ROS packages not installed: the ROS node tests will be skipped"
    apt_install python3-diagnostic-msgs python3-visualization-msgs \
      || say "diagnostic_msgs/visualization_msgs not installed: the plane and motion nodes will not start"
  else
    say "not Debian's python3: skipping ROS packages (ROS node tests will be skipped)"
  fi
fi

if [ "$want_test" = 1 ] && [ -n "$debian" ]; then
  say "chromium (apt-get): the report's browser test (tests/io/test_report_browser.py)"
  apt_install chromium || say "chromium not installed: the report browser test will be skipped (it fails under CI=true)"
fi

# venv support (Debian splits it out of python3)
if ! "$PY" -c 'import venv, ensurepip' 2>/dev/null; then
  say "python3-venv (apt-get)"
  apt_install python3-venv
fi

if [ -x .venv/bin/python ] && ! .venv/bin/python -c 'import sys' 2>/dev/null; then
  say "removing broken .venv"; rm -rf .venv
fi
if [ ! -x .venv/bin/python ]; then
  flags=""
  [ "$PY" = /usr/bin/python3 ] && flags="--system-site-packages"
  say "creating .venv $flags"
  "$PY" -m venv $flags .venv
fi

extras=""
[ "$want_test" = 1 ] && extras="[test]"
say "pip install -e .$extras"
.venv/bin/python -m pip install -q --disable-pip-version-check -U pip
.venv/bin/python -m pip install -q --disable-pip-version-check -e ".$extras"
say "done: $(.venv/bin/vinerow --version)"
