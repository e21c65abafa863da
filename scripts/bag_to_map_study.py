#!/usr/bin/env python3
"""The bag path against the geometry-level graph (docs/results/bag-to-map.md).

For each preset and seed: a rendered 10 m row at 10 Hz (`simulate --render`),
mapped from its bag (`rowslam map RUN/bag --detections-topic /side/detections`,
joint and paper) and solved from the geometry-level graph of the same run
(`RUN/graph.json`), all scored by `eval`. Rendered runs already in OUT are reused.

Usage: python3 scripts/bag_to_map_study.py [--seeds 1,2,3]
           [--presets conventional,organic,windy] [--length-m 10] [--fps 10]
           [--out out/bag-study] [--bin BIN]
Prints a Markdown table per preset and the means; writes OUT/bag_to_map.json.
"""
import argparse, json, os, statistics, subprocess, sys


def sh(binary, *args):
    out = subprocess.run([binary, *args], capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit("rowslam %s failed:\n%s" % (" ".join(args), out.stderr))
    return out.stdout


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--presets", default="conventional,organic,windy")
    ap.add_argument("--length-m", type=float, default=10.0)
    ap.add_argument("--fps", type=float, default=10.0)
    ap.add_argument("--out", default="out/bag-study")
    ap.add_argument("--bin", default=os.environ.get("ROWSLAM_BIN", "rowslam"))
    a = ap.parse_args()
    seeds = [int(s) for s in a.seeds.split(",")]
    rows = []
    for preset in a.presets.split(","):
        for seed in seeds:
            run = os.path.join(a.out, "%s-%d" % (preset, seed))
            if not os.path.exists(os.path.join(run, "bag", "metadata.yaml")):
                sh(a.bin, "simulate", "--preset", preset, "--seed", str(seed), "--length-m",
                   str(a.length_m), "--render", "--fps", str(a.fps), "-o", run, "--force")
            row = {"preset": preset, "seed": seed}
            for config in ("joint", "paper"):
                mapped = os.path.join(run, "map")
                summary = json.loads(sh(a.bin, "map", os.path.join(run, "bag"), "-o", mapped,
                                        "--detections-topic", "/side/detections",
                                        "--config", config, "--force", "--json"))
                row["bag_" + config] = summary["metrics"]
                row["bag_seconds"] = sum(s["seconds"] for s in summary["stages"].values())
                result = os.path.join(run, config + ".result.json")
                sh(a.bin, "optimize", os.path.join(run, "graph.json"), "--config", config, "-o", result)
                row["graph_" + config] = json.loads(sh(a.bin, "eval", result, "--json"))
            rows.append(row)
            print("%s seed %d: joint ε1 bag %.2f graph %.2f cm; paper %.2f / %.2f; recall %.3f / %.3f; precision %.3f / %.3f"
                  % (preset, seed, row["bag_joint"]["eps1_cm"], row["graph_joint"]["eps1_cm"],
                     row["bag_paper"]["eps1_cm"], row["graph_paper"]["eps1_cm"],
                     row["bag_joint"]["recall"], row["graph_joint"]["recall"],
                     row["bag_joint"]["precision"], row["graph_joint"]["precision"]), file=sys.stderr)
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "bag_to_map.json"), "w") as f:
        json.dump(rows, f, indent=1)
    mean = lambda v: statistics.fmean(v)
    print("| preset | joint ε1 bag cm | joint ε1 graph cm | ratio | paper ε1 bag cm | paper ε1 graph cm | ratio "
          "| joint recall bag / graph | joint precision bag / graph | abs RMSE bag / graph cm |")
    print("|---|---:|---:|---:|---:|---:|---:|---|---|---|")
    for preset in a.presets.split(","):
        r = [x for x in rows if x["preset"] == preset]
        g = lambda key, m: mean([x[key][m] for x in r])
        print("| %s | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.3f / %.3f | %.3f / %.3f | %.1f / %.1f |" % (
            preset, g("bag_joint", "eps1_cm"), g("graph_joint", "eps1_cm"),
            g("bag_joint", "eps1_cm") / g("graph_joint", "eps1_cm"),
            g("bag_paper", "eps1_cm"), g("graph_paper", "eps1_cm"),
            g("bag_paper", "eps1_cm") / g("graph_paper", "eps1_cm"),
            g("bag_joint", "recall"), g("graph_joint", "recall"),
            g("bag_joint", "precision"), g("graph_joint", "precision"),
            g("bag_joint", "abs_rmse_cm"), g("graph_joint", "abs_rmse_cm")))
    print("\nmap wall time per bag: %.1f–%.1f s" % (min(x["bag_seconds"] for x in rows), max(x["bag_seconds"] for x in rows)))


if __name__ == "__main__":
    main()
