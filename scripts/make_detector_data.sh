#!/usr/bin/env bash
# Renders the stalk detector's training set: side-camera frames with their truth
# boxes in COCO format (`simulate --render --export-coco`), 10 m rows at 2 Hz of
# the conventional, organic and windy presets at every growth stage V5–V12, two
# seeds each (1001–1002 train, 1003 validation). The seeds the detector is scored
# on (scripts/detector_eval.sh, 1–99) are never rendered here.
#   scripts/make_detector_data.sh [OUT]     (default out/detector-data)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/detector-data}
bin=$(scripts/build.sh)
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
mkdir -p "$out/train" "$out/val"
for preset in conventional organic windy; do
    for stage in 5 6 7 8 9 10 11 12; do
        for seed in 1001 1002 1003; do
            split=train
            [ "$seed" = 1003 ] && split=val
            name="$preset-v$stage-$seed"
            [ -f "$out/$split/$name/annotations.json" ] && continue
            "$bin" simulate --preset "$preset" --seed "$seed" --length-m 10 \
                --set render.growth_stage="$stage" --render --fps 2 \
                --export-coco "$out/$split/$name" -o "$scratch/run" --force >/dev/null
            rm -rf "$scratch/run"
            echo "$split/$name: $(ls "$out/$split/$name/images" | wc -l) frames"
        done
    done
done
