#!/usr/bin/env python3
"""The paper's RANSAC plane-distance estimator against the convex L1 + total-variation
one (`simulate --sfm-estimator ransac|l1|huber`) on outlier-laden matches: the
conventional preset with `features.outlier_fraction` raised, 30 m rows, seeds 1..N.
Per estimator and outlier share: the SfM distances the graph got, and the paper and
joint configurations' ε1 and absolute RMSE (means over seeds).
Usage: python3 scripts/sfm_study.py [--seeds 5] [--fractions 0.1,0.3,0.5,0.7]
"""
import argparse, json, os, statistics, subprocess, tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--fractions", default="0.1,0.3,0.5,0.7")
    ap.add_argument("--estimators", default="ransac,l1,huber")
    ap.add_argument("--bin", default=None)
    a = ap.parse_args()
    binary = a.bin or subprocess.check_output([os.path.join(ROOT, "scripts/build.sh")], text=True).strip()
    print("conventional, 30 m, seeds 1–%d, means" % a.seeds)
    print("| outliers | estimator | SfM distances | paper ε1 cm | paper abs RMSE cm | joint ε1 cm | joint abs RMSE cm |")
    print("|---:|---|---:|---:|---:|---:|---:|")
    for frac in a.fractions.split(","):
        for est in a.estimators.split(","):
            rows = []
            with tempfile.TemporaryDirectory() as tmp:
                for seed in range(1, a.seeds + 1):
                    run = os.path.join(tmp, "r%d" % seed)
                    sim = json.loads(subprocess.check_output([binary, "simulate", "--preset", "conventional", "--seed", str(seed), "--length-m", "30",
                                                              "--set", "features.outlier_fraction=" + frac, "--sfm-estimator", est, "-o", run, "--json"]))
                    m = {}
                    for config in ["paper", "joint"]:
                        out = os.path.join(run, config + ".result.json")
                        subprocess.check_call([binary, "optimize", os.path.join(run, "graph.json"), "--config", config, "-o", out], stdout=subprocess.DEVNULL)
                        m[config] = json.loads(subprocess.check_output([binary, "eval", out, "--json"]))
                    rows.append((sim["build"]["sfm_estimates"], m))
            # Metrics that could not be computed (no matched pair) are null: NaN here.
            mean = lambda f: statistics.mean(float("nan") if f(r) is None else f(r) for r in rows)
            print("| %s | %s | %.0f | %.2f | %.2f | %.2f | %.2f |" % (
                frac, est, mean(lambda r: r[0]), mean(lambda r: r[1]["paper"]["eps1_cm"]), mean(lambda r: r[1]["paper"]["abs_rmse_cm"]),
                mean(lambda r: r[1]["joint"]["eps1_cm"]), mean(lambda r: r[1]["joint"]["abs_rmse_cm"])), flush=True)


if __name__ == "__main__":
    main()
