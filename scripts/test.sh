#!/usr/bin/env bash
# Run every fpj test: set up the workspace if needed, lint with ruff, type-check with mypy,
# run pytest.
# Usage: bash scripts/test.sh [pytest args...]     (e.g. -k thermal, -m "not slow")
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$ROOT/scripts/setup.sh"
cd "$ROOT"
# shellcheck disable=SC1091
source scripts/env.sh
echo "test: ruff check"
ruff check .
ruff format --check --quiet . || { echo "test: ruff format would change files (run: ruff format .)"; exit 1; }
echo "test: mypy (pyproject.toml [tool.mypy]; strict on the pure cores, fpj_common.machine_profile, fpj_recording.bag)"
mypy
# two pytest-xdist workers (a ROS domain of their own each, tests/conftest.py); a test file
# stays on one worker (its module fixtures run once); FPJ_TEST_WORKERS=0 runs in this process
workers="${FPJ_TEST_WORKERS:-2}"
echo "test: pytest on $workers workers (discovery $ROS_AUTOMATIC_DISCOVERY_RANGE)"
# pytest exits 5 when it collected no test: that is a failure here too
python -m pytest -n "$workers" --dist loadfile "$@"
