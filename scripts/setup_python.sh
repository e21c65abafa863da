#!/usr/bin/env bash
# Creates .venv with the Python tools the tests and benchmarks use (GTSAM 4.3, the
# peer). Idempotent: a venv that has them costs a second.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
if ! .venv/bin/python -c "import gtsam, numpy; assert gtsam.__version__ == '4.3.0'" 2>/dev/null; then
    .venv/bin/pip install --quiet gtsam==4.3.0 numpy
fi
