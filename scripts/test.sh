#!/usr/bin/env bash
# Install what the tests need (test tools, Debian's ROS 1 packages) and run the whole suite:
# ruff, mypy --strict on src/, then pytest.  Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install.sh --test
export MPLBACKEND=Agg
export ROS_HOSTNAME=127.0.0.1
export ROS_HOME="${ROS_HOME:-$(mktemp -d)}"
echo "[test] ruff"
.venv/bin/ruff check src tests bench
echo "[test] mypy --strict src/"
.venv/bin/mypy
echo "[test] pytest"
set +e
.venv/bin/python -m pytest "$@"
rc=$?
set -e
if [ "$rc" = 5 ]; then
  echo "[test] pytest collected no tests: that is a failure" >&2
  exit 1
fi
exit "$rc"
