#!/usr/bin/env bash
# The system packages the build needs on a fresh Debian 12 machine: OpenCV 4.6
# (the vision frontend's SIFT) and the clang the opencv crate generates its
# bindings with. Idempotent: nothing runs when they are installed.
set -euo pipefail
missing=()
for p in clang libclang-dev libopencv-dev; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo="sudo"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
fi
