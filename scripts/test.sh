#!/usr/bin/env bash
# The test suite: installs the Python peer (GTSAM) used as independent truth, then
# runs every Rust test in release mode.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup_system.sh
scripts/setup_python.sh
# The GTSAM scorer lives in ../shared/bench (beside the project); without it the
# cross-check test says it is skipped.
if [ -f ../shared/bench/score_g2o.py ]; then
    export ROWSLAM_PYTHON="$PWD/.venv/bin/python"
fi
# The exports are opened by the tools their users have (rerun-sdk, evo, geojson).
export ROWSLAM_TOOLS_PYTHON="$PWD/.venv/bin/python"
cargo test --release
