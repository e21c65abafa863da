#!/usr/bin/env python3
"""Paper against joint where the field is less kind (docs/results/robustness.md):
no GNSS after the start, wide lateral scatter with strong leans, bending rows on a
cross-slope, and the straight rows of the same slope to compare them with. Every
number comes from `rowslam simulate`, `optimize` and `eval --json`.

Usage: python3 scripts/robustness_study.py [--seeds 1,2,3,4,5] [--length-m 30]
           [--out out/robustness] [--bin BIN] [--only NAME,...]
Prints one Markdown table per condition; writes OUT/robustness.json.
"""
import argparse, json, os, statistics, subprocess, sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from corn_study import sh, simulate  # noqa: E402

NO_GNSS = ["gnss.rate_hz=0.001"]
CONDITIONS = {
    # name: (presets, scenario overrides)
    "no-gnss": (["consistent", "conventional", "organic", "windy"], NO_GNSS),
    "scatter": (["conventional"], ["field.lateral_scatter_m=0.04", "field.lean_sd_deg=6", "field.lean_max_deg=12"]),
    "bending": (["conventional"], ["field.curvature_amplitude_m=0.3", "field.slope_deg=4", "field.slope_azimuth_deg=90"]),
    "straight": (["conventional"], ["field.curvature_amplitude_m=0.0", "field.slope_deg=4", "field.slope_azimuth_deg=90"]),
}


def mean(v):
    v = [x for x in v if x is not None]
    return statistics.fmean(v) if v else float("nan")


def run_one(binary, out, preset, seed, length, sets):
    graph = simulate(binary, out, preset, seed, length, sets)
    metrics = {}
    for config in ("paper", "joint"):
        result = os.path.join(os.path.dirname(graph), config + ".result.json")
        sh(binary, "optimize", graph, "--config", config, "-o", result)
        metrics[config] = json.loads(sh(binary, "eval", result, "--json"))
    return metrics


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="1,2,3,4,5")
    ap.add_argument("--length-m", type=float, default=30.0)
    ap.add_argument("--out", default="out/robustness")
    ap.add_argument("--bin", default=os.environ.get("ROWSLAM_BIN", "rowslam"))
    ap.add_argument("--only", default=",".join(CONDITIONS))
    a = ap.parse_args()
    seeds = [int(s) for s in a.seeds.split(",")]
    study = {}
    for name in a.only.split(","):
        presets, sets = CONDITIONS[name]
        print("### %s (%s), %g m rows, seeds %s\n" % (name, " ".join(sets), a.length_m, a.seeds))
        print("| preset | paper ε1 cm | joint ε1 cm | ε1 improvement | paper abs RMSE cm | joint abs RMSE cm "
              "| paper recall | joint recall | paper precision | joint precision | mean \\|scale − true\\| % |")
        print("|---|" + "---:|" * 10)
        for preset in presets:
            rows = [run_one(a.bin, os.path.join(a.out, name), preset, s, a.length_m, sets) for s in seeds]
            study["%s/%s" % (name, preset)] = rows
            p = lambda k: mean([r["paper"][k] for r in rows])
            j = lambda k: mean([r["joint"][k] for r in rows])
            gain = mean([(r["paper"]["eps1_cm"] - r["joint"]["eps1_cm"]) / r["paper"]["eps1_cm"] for r in rows])
            # The joint's estimate where it has k0, else the odometry's own (0).
            scale = mean([100 * abs((r["joint"]["odometry_scale"] or 0.0) - r["joint"]["odometry_scale_true"])
                          for r in rows])
            print("| %s | %.2f | %.2f | %.0f %% | %.1f | %.1f | %.3f | %.3f | %.3f | %.3f | %.2f |" % (
                preset, p("eps1_cm"), j("eps1_cm"), 100 * gain, p("abs_rmse_cm"), j("abs_rmse_cm"),
                p("recall"), j("recall"), p("precision"), j("precision"), scale))
        print()
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "robustness.json"), "w") as f:
        json.dump(study, f, indent=1)


if __name__ == "__main__":
    main()
