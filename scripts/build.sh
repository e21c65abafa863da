#!/usr/bin/env bash
# Builds the release binary; prints its path. CARGO_TARGET_DIR is honoured.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup_system.sh
cargo build --release --quiet
echo "${CARGO_TARGET_DIR:-target}/release/rowslam"
