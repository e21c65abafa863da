#!/usr/bin/env python3
"""`rowslam map` with its own vision against the simulator's boxes
(docs/results/vision-map.md).

For each preset and seed: a rendered 10 m row (`simulate --render`, reused
when OUT already holds it), mapped from its bag once per frontend:
- `sort`: the shipped detector on the side frames and SORT (the default);
- `lk`: the same detector and the paper's optical-flow baseline;
- `topic`: the bag's `/side/detections` (the simulated detector and tracker);
each solved `joint` by `map`, then `paper` from the same OUT/graph.json by
`optimize`, both scored by `eval` against OUT/truth.json.

Usage: python3 scripts/vision_map_study.py [--seeds 1,2,3]
           [--presets conventional,organic,windy] [--fps 10] [--length-m 10]
           [--frontends sort,lk,topic] [--map-args "--sort-iou 0.1"]
           [--out out/vision] [--bin BIN] [--json FILE]
Prints a Markdown table of the means per preset and frontend (and one line per
run on stderr); --json writes every run's metrics and stage times.
"""
import argparse, json, os, shlex, statistics, subprocess, sys

FRONTENDS = {
    "sort": ["--detector", "--tracker", "sort"],
    "lk": ["--detector", "--tracker", "lk"],
    "topic": ["--detections-topic", "/side/detections"],
}


def sh(binary, *args):
    out = subprocess.run([binary, *args], capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit("rowslam %s failed:\n%s" % (" ".join(args), out.stderr))
    return out.stdout


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--presets", default="conventional,organic,windy")
    ap.add_argument("--fps", type=float, default=10.0)
    ap.add_argument("--length-m", type=float, default=10.0)
    ap.add_argument("--frontends", default="sort,lk,topic")
    ap.add_argument("--map-args", default="", help="more flags for every vision `map`")
    ap.add_argument("--out", default="out/vision")
    ap.add_argument("--bin", default=os.environ.get("ROWSLAM_BIN", "rowslam"))
    ap.add_argument("--json")
    a = ap.parse_args()
    rows = []
    for preset in a.presets.split(","):
        for seed in [int(s) for s in a.seeds.split(",")]:
            run = os.path.join(a.out, "%s-%d" % (preset, seed))
            if not os.path.exists(os.path.join(run, "bag", "metadata.yaml")):
                sh(a.bin, "simulate", "--preset", preset, "--seed", str(seed), "--length-m",
                   str(a.length_m), "--render", "--fps", str(a.fps), "-o", run, "--force")
            for frontend in a.frontends.split(","):
                out = os.path.join(run, "map-" + frontend)
                extra = shlex.split(a.map_args) if frontend != "topic" else []
                summary = json.loads(sh(a.bin, "map", os.path.join(run, "bag"), "-o", out, "--force",
                                        "--json", *FRONTENDS[frontend], *extra))
                row = {"preset": preset, "seed": seed, "frontend": frontend,
                       "joint": summary["metrics"], "wall_s": summary["wall_s"],
                       "bag_s": summary["bag_duration_s"],
                       "stages": {k: v["seconds"] for k, v in summary["stages"].items()},
                       "counts": {k: v["counts"] for k, v in summary["stages"].items()}}
                paper = os.path.join(out, "paper.result.json")
                sh(a.bin, "optimize", os.path.join(out, "graph.json"), "--config", "paper", "-o", paper)
                row["paper"] = json.loads(sh(a.bin, "eval", paper, "--json"))
                rows.append(row)
                j, p = row["joint"], row["paper"]
                print("%s-%d %s: joint ε1 %.2f cm recall %.3f precision %.3f dup %.3f | paper ε1 %.2f | %.1f s"
                      % (preset, seed, frontend, j["eps1_cm"], j["recall"], j["precision"],
                         j["duplicates"], p["eps1_cm"], row["wall_s"]), file=sys.stderr)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    mean = statistics.fmean
    print("| preset | frontend | joint ε1 cm | paper ε1 cm | joint vs paper | recall | precision | duplicates | abs RMSE cm | ε2 px | map s |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for preset in a.presets.split(","):
        for frontend in a.frontends.split(","):
            r = [x for x in rows if x["preset"] == preset and x["frontend"] == frontend]
            if not r:
                continue
            g = lambda c, k: mean([x[c][k] for x in r])
            gain = mean([(x["paper"]["eps1_cm"] - x["joint"]["eps1_cm"]) / x["paper"]["eps1_cm"] for x in r])
            print("| %s | %s | %.2f | %.2f | −%.0f %% | %.3f | %.3f | %.3f | %.1f | %.1f | %.1f |" % (
                preset, frontend, g("joint", "eps1_cm"), g("paper", "eps1_cm"), 100 * gain,
                g("joint", "recall"), g("joint", "precision"), g("joint", "duplicates"),
                g("joint", "abs_rmse_cm"), g("joint", "eps2_px"), mean([x["wall_s"] for x in r])))


if __name__ == "__main__":
    main()
