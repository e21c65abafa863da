#!/usr/bin/env bash
# Regenerates the shipped simulated runs in datasets/ (tests check they are what
# these commands make, byte for byte).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=$(scripts/build.sh)
"$bin" simulate --preset conventional --seed 1 --length-m 10 -o datasets/field/conventional-10m --force
# One small rendered run per preset: 424x240 at 1 Hz, JPEG quality 80, each < 5 MB.
for preset in conventional organic windy consistent; do
    length=2.5
    # Two side cameras (both rows): a shorter row to stay under 5 MB.
    [ "$preset" = consistent ] && length=1.5
    "$bin" simulate --preset "$preset" --seed 1 --length-m "$length" --set run.headland_m=0.5 \
        --camera-model d435-424x240 --render --fps 1 --jpeg-quality 80 \
        -o "datasets/rendered/$preset" --force
done
du -sh datasets/rendered/* datasets
