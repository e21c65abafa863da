#!/usr/bin/env python3
"""Opens rowslam's exports in their own tools and checks them against the result file:

- the .rrd with the rerun-sdk of the crate's version: entities present, instance
  counts (stalk cylinders and labels, covariance ellipsoids, keyframes, plane patches,
  one residual sample per factor of each kind);
- the GeoJSON with the `geojson` package (valid RFC 7946), each stalk's WGS84
  coordinates turned back into local ENU by pymap3d within 1 mm of the result;
- the CSV: one row per stalk, positions equal to the result's;
- the TUM file read by evo; evo's APE (what `evo_ape tum REF EST --align` computes:
  association within 10 ms, SE(3) Umeyama, translation RMSE) against the truth
  equal to `rowslam eval --tum EST --ref REF` within 1e-6 m; the same on every
  extra (REF, EST) pair given with --pair.

Prints one JSON summary; exits 1 with the reasons when a check fails.
Usage: check_exports.py --rowslam BIN --result R --run RUN --rrd F --geojson F --csv F --tum F [--pair REF EST]...
"""
import argparse, csv, json, os, subprocess, sys, tempfile

failures = []


def check(ok, message):
    if not ok:
        failures.append(message)
    return ok


def evo_ate(ref_path, est_path):
    from evo.core import metrics, sync
    from evo.main_ape import ape
    from evo.tools import file_interface
    ref = file_interface.read_tum_trajectory_file(ref_path)
    est = file_interface.read_tum_trajectory_file(est_path)
    ref, est = sync.associate_trajectories(ref, est, max_diff=0.01)
    result = ape(ref, est, pose_relation=metrics.PoseRelation.translation_part, align=True, correct_scale=False)
    return result.stats["rmse"], est.num_poses


def rowslam_ate(binary, ref_path, est_path):
    out = subprocess.check_output([binary, "eval", "--tum", est_path, "--ref", ref_path, "--json"], text=True)
    return json.loads(out)["ate_m"]


def rrd_counts(path):
    import rerun.experimental as rx
    store = rx.RrdReader(path).store()
    entities = set(store.schema().entity_paths())
    counts, rows = {}, {}
    for chunk in store.stream().to_chunks():
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if ":" not in name or name.startswith("rerun."):
                continue
            column = batch.column(batch.schema.get_field_index(name))
            key = chunk.entity_path + ":" + name
            rows[key] = rows.get(key, 0) + chunk.num_rows
            counts[key] = counts.get(key, 0) + sum(len(v) for v in column.to_pylist() if v is not None)
    return entities, counts, rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rowslam", required=True)
    ap.add_argument("--result", required=True)
    ap.add_argument("--run", required=True, help="the run folder (graph.json, truth.json)")
    ap.add_argument("--rrd")
    ap.add_argument("--geojson")
    ap.add_argument("--csv")
    ap.add_argument("--tum")
    ap.add_argument("--pair", nargs=2, action="append", default=[], metavar=("REF", "EST"))
    a = ap.parse_args()
    result = json.load(open(a.result))
    graph = json.load(open(os.path.join(a.run, "graph.json")))
    truth = json.load(open(os.path.join(a.run, "truth.json")))
    stalks = result["stalks"]
    keys = [s["key"] for s in stalks]
    poses = [p for p in result["poses"] if p["key"].startswith("x")]
    summary = {"stalks": len(stalks), "keyframes": len(poses)}

    if a.rrd:
        entities, counts, rows = rrd_counts(a.rrd)
        for e in ["/world/trajectory", "/world/keyframes", "/world/rover", "/world/ground_planes",
                  "/world/corn_planes", "/world/stalks", "/residuals/cost_by_kind", "/residuals/table"]:
            check(e in entities, "rrd: entity %s missing (has %s)" % (e, sorted(entities)))
        for cam in graph["cameras"]:
            check("/world/rover/" + cam["name"] in entities, "rrd: camera %s missing" % cam["name"])
        check(counts.get("/world/stalks:Cylinders3D:centers") == len(stalks),
              "rrd: %s stalk cylinders, result has %d" % (counts.get("/world/stalks:Cylinders3D:centers"), len(stalks)))
        import rerun.experimental as rx
        labels = []
        for chunk in rx.RrdReader(a.rrd).store().stream().to_chunks():
            if chunk.entity_path == "/world/stalks":
                b = chunk.to_record_batch()
                labels += b.column(b.schema.get_field_index("Cylinders3D:labels"))[0].as_py()
        check(labels == keys, "rrd: stalk labels differ from the result's keys")
        with_cov = sum(1 for s in stalks if s.get("covariance"))
        if with_cov:
            check(counts.get("/world/stalks/covariance:Ellipsoids3D:centers") == with_cov,
                  "rrd: %s ellipsoids for %d stalks with covariances" % (counts.get("/world/stalks/covariance:Ellipsoids3D:centers"), with_cov))
        check(counts.get("/world/keyframes:Points3D:positions") == len(poses), "rrd: keyframe count")
        check(rows.get("/world/rover:Transform3D:translation") == len(poses),
              "rrd: %s rover poses for %d keyframes" % (rows.get("/world/rover:Transform3D:translation"), len(poses)))
        grounds = sum(1 for p in result["planes"] if p["key"].startswith("g"))
        check(counts.get("/world/ground_planes:Mesh3D:vertex_positions") == 4 * grounds, "rrd: ground patches")
        check(counts.get("/residuals/cost_by_kind:BarChart:values", 0) >= 1, "rrd: no residual bars")
        # One whitened-error sample per factor of each kind, on the keyframe timeline.
        per_kind = {}
        for f in graph["factors"]:
            per_kind[f["kind"]] = per_kind.get(f["kind"], 0) + 1
        for kind, n in per_kind.items():
            got = rows.get("/residuals/%s:Scalars:scalars" % kind)
            check(got == n, "rrd: %s residual samples of %s for %d factors" % (got, kind, n))
        summary["rrd_entities"] = len(entities)

    if a.geojson:
        import geojson, geojson.geometry, pymap3d
        # geojson rounds coordinates to 6 decimals (≈ 0.1 m) unless told otherwise.
        geojson.geometry.DEFAULT_PRECISION = 12
        doc = geojson.load(open(a.geojson))
        check(doc.is_valid, "geojson: not valid: %s" % doc.errors())
        points = [f for f in doc["features"] if f["geometry"]["type"] == "Point"]
        check(len(points) == len(stalks), "geojson: %d points for %d stalks" % (len(points), len(stalks)))
        o = truth["origin"]
        worst = 0.0
        by_key = {s["key"]: s for s in stalks}
        for f in points:
            lon, lat, h = f["geometry"]["coordinates"]
            e, n, u = pymap3d.geodetic2enu(lat, lon, h, o["latitude_deg"], o["longitude_deg"], o["altitude_m"])
            g = by_key[f["properties"]["id"]]["ground_point"]
            worst = max(worst, ((e - g[0]) ** 2 + (n - g[1]) ** 2 + (u - g[2]) ** 2) ** 0.5)
        check(worst <= 1e-3, "geojson: a stalk inverts %.6f m from its ENU position" % worst)
        lines = [f for f in doc["features"] if f["geometry"]["type"] == "LineString"]
        check(len(lines) == 1 and len(lines[0]["geometry"]["coordinates"]) == len(poses), "geojson: trajectory")
        summary["geojson_worst_inversion_m"] = worst

    if a.csv:
        table = list(csv.DictReader(open(a.csv)))
        check([r["id"] for r in table] == keys, "csv: ids differ from the result's")
        err = max((abs(float(r[c]) - s["ground_point"][i]) for r, s in zip(table, stalks)
                   for i, c in enumerate(["east_m", "north_m", "up_m"])), default=0.0)
        check(err < 1e-6, "csv: positions differ by %g m" % err)
        check(all(int(r["track_length"]) == len(s["detections"]) for r, s in zip(table, stalks)), "csv: track lengths")

    pairs = list(a.pair)
    if a.tum:
        from evo.tools import file_interface
        traj = file_interface.read_tum_trajectory_file(a.tum)
        check(traj.num_poses == len(poses), "tum: evo reads %d poses for %d keyframes" % (traj.num_poses, len(poses)))
        ref = os.path.join(tempfile.mkdtemp(), "truth.tum")
        with open(ref, "w") as f:
            for stamp, p in zip(graph["keyframe_stamps"], truth["trajectory"]):
                w, x, y, z = p["quaternion"]
                f.write("%.9f %.9f %.9f %.9f %.12f %.12f %.12f %.12f\n" % (stamp, *p["translation"], x, y, z, w))
        pairs.insert(0, (ref, a.tum))
    summary["ate"] = []
    for ref, est in pairs:
        ours, (theirs, n) = rowslam_ate(a.rowslam, ref, est), evo_ate(ref, est)
        check(abs(ours - theirs) <= 1e-6, "ATE %s vs %s: rowslam %.9f, evo %.9f" % (est, ref, ours, theirs))
        summary["ate"].append({"est": os.path.basename(est), "rowslam_m": ours, "evo_m": theirs, "poses": n})

    summary["failures"] = failures
    print(json.dumps(summary))
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
