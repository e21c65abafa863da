#!/usr/bin/env bash
# The main job on the shipped data.
# 0. A recorded field run mapped from its bag: a 5 m conventional row rendered at
#    10 Hz (a ROS 2 bag of three RGB-D cameras, IMU, odometry and GNSS),
#    `rowslam map` on the bag (the stalk detector and SORT on its side frames),
#    its metrics against the run's truth, and the map exported to rerun; the
#    detector alone on the run's side frames (`rowslam detect`), scored against
#    the frames' truth boxes.
# 1. The corn row in datasets/field/conventional-10m (a simulated 10 m run; its
#    README line says how to regenerate it): the paper's estimator and the joint
#    optimizer, and their accuracy against the run's truth; the joint map (with
#    covariances) exported to rerun, CSV, GeoJSON and TUM.
# 2. The real pose graphs in datasets/posegraph, from their own guess and from the
#    chordal start, final costs beside GTSAM 4.3's.
# 3. A shipped rendered run (datasets/rendered/organic, a ROS 2 bag): its topics,
#    and the realism checks of its front depth and truth boxes.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=$(scripts/build.sh)
# .venv: the ONNX Runtime library the detector loads, and the rerun viewer.
scripts/setup_python.sh
out=${OUT:-out/demo}
mkdir -p "$out"
echo "== a field run from its bag: render 5 m at 10 Hz, then rowslam map (detector + SORT)"
if [ ! -f "$out/run/bag/metadata.yaml" ] || [ ! -f "$out/run-coco/annotations.json" ]; then
    "$bin" simulate --preset conventional --seed 1 --length-m 5 --render --fps 10 \
        --export-coco "$out/run-coco" -o "$out/run" --force
fi
"$bin" map "$out/run/bag" -o "$out/bag-map" --force
"$bin" export "$out/bag-map/joint.result.json" --rerun "$out/bag-map.rrd"
echo "open the map with: .venv/bin/rerun $out/bag-map.rrd"
echo
echo "== the stalk detector (datasets/models/stalk_detector.onnx) on the run's side frames"
"$bin" detect "$out/run" -o "$out/detections.json"
"$bin" eval-detections "$out/run-coco/annotations.json" "$out/detections.json"
echo
run=datasets/field/conventional-10m
echo "== corn row $run: paper vs joint (metrics against $run/truth.json)"
"$bin" optimize "$run/graph.json" --config paper -o "$out/paper.result.json"
"$bin" optimize "$run/graph.json" --config joint --covariances -o "$out/joint.result.json"
"$bin" eval "$out/paper.result.json" "$out/joint.result.json"
echo
echo "== the joint map out: rerun, CSV (local ENU), GeoJSON (WGS84), TUM"
"$bin" export "$out/joint.result.json" --rerun "$out/map.rrd" --csv "$out/stalks.csv" \
    --geojson "$out/stalks.geojson" --tum "$out/trajectory.tum"
echo "open the map with: rerun $out/map.rrd   (the viewer: pip install rerun-sdk==0.36.3)"
echo
echo "== pose graphs in datasets/posegraph"
printf '%-18s %-8s %16s %16s %6s %9s\n' file init final_cost gtsam_lm iters seconds
for f in datasets/posegraph/*.g2o; do
    name=$(basename "$f")
    for init in file chordal; do
        json=$("$bin" g2o solve "$f" --init "$init" --json -o "$out/${name%.g2o}.$init.g2o")
        python3 - "$json" "$name" "$init" <<'PY'
import json, sys
r = json.loads(sys.argv[1]); ref = json.load(open("datasets/posegraph/reference_costs.json"))[sys.argv[2]]
print("%-18s %-8s %16.9f %16.9f %6d %9.3f" % (sys.argv[2], sys.argv[3], r["final_cost"], ref["gtsam_lm"], r["iterations"], r["solve_seconds"]))
PY
    done
done
echo
echo "== a rendered run: datasets/rendered/organic/bag (ROS 2 bag of three RGB-D cameras)"
"$bin" bag info datasets/rendered/organic/bag
"$bin" realism datasets/rendered/*/
echo "results written to $out/"
