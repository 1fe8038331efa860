#!/usr/bin/env bash
# Build the sdist and wheel, check them with twine, install the wheel into a fresh venv outside
# the repository and run the console scripts from there:
#   scripts/wheel_check.sh [python]    (make dist)
set -euo pipefail
PY=${1:-.venv/bin/python}
ROOT=$(pwd)
rm -rf dist
"$PY" -m build --sdist --wheel --outdir dist . >/dev/null
"$PY" -m twine check --strict dist/*
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
python3 -m venv "$WORK/venv"
"$WORK/venv/bin/pip" install --quiet --upgrade pip
"$WORK/venv/bin/pip" install --quiet torch==2.13.0  # the CPU build, as make install does
WHEEL=$(ls "$ROOT"/dist/*.whl)
"$WORK/venv/bin/pip" install --quiet "${WHEEL}[train,ompl]"
cd "$WORK"
"$WORK/venv/bin/hrm-train" --algo ppo -n 512 -f "$WORK/logs" >/dev/null
test -f "$WORK/logs/ppo/HRMAvoid-v0_1/HRMAvoid-v0.zip"
"$WORK/venv/bin/hrm-evaluate" --suite tiny --out "$WORK/results" >/dev/null
test -s "$WORK/results/evaluation.csv"
echo "wheel check passed: $(basename "$WHEEL") installs outside the repository; hrm-train and hrm-evaluate run"
