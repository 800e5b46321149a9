#!/usr/bin/env bash
# The whole test suite: set-up (with test extras), ruff, then pytest over tests/.
# pytest's exit code 5 ("no tests collected") is a failure like any other non-zero code.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --test
.venv/bin/ruff check .
mkdir -p test-artifacts
set +e
.venv/bin/python -m pytest "$@"
rc=$?
set -e
if [[ $rc -eq 5 ]]; then echo "test: no tests were collected — failing" >&2; exit 1; fi
exit $rc
