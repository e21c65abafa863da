#!/usr/bin/env python3
"""Consistency of the stalk covariances: over N seeds of a preset, every matched stalk's
NEES eᵀΣ⁻¹e (e = estimated − true ground point, Σ its 3×3 marginal from
`optimize --covariances`). With right covariances the NEES of one stalk is χ²(3).

Reported per preset: the average NEES over all matched stalks of all seeds, and the
average over one stalk per seed (the one nearest the middle of the row: independent
samples, so N·mean ~ χ²(3N)); both against the two-sided 95 % interval of that χ²
mean, [χ²(0.025; 3N), χ²(0.975; 3N)] / N. Stalks of one run share the trajectory's
errors, so the all-stalk mean is not itself χ²-distributed; it is reported as the
issue asks, beside the independent one.
Usage: python3 scripts/nees_study.py [--seeds 50] [--presets consistent,conventional] [--length-m 30]
"""
import argparse, json, os, statistics, subprocess, sys, tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def chi2_quantile(p, k):
    """Wilson-Hilferty approximation (error < 1e-3 relative for k ≥ 30)."""
    z = statistics.NormalDist().inv_cdf(p)
    return k * (1 - 2 / (9 * k) + z * (2 / (9 * k)) ** 0.5) ** 3


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--presets", default="consistent,conventional,organic,windy")
    ap.add_argument("--length-m", type=float, default=30.0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--bin", default=None)
    a = ap.parse_args()
    binary = a.bin or subprocess.check_output([os.path.join(ROOT, "scripts/build.sh")], text=True).strip()
    n = a.seeds
    lo, hi = chi2_quantile(0.025, 3 * n) / n, chi2_quantile(0.975, 3 * n) / n
    print("%d seeds, %.0f m rows; 95 %% interval of a χ²(3·%d)/%d mean: [%.3f, %.3f]" % (n, a.length_m, n, n, lo, hi))
    print("| preset | stalks | mean NEES (all stalks) | in interval | mean NEES (one per seed) | in interval | median 1-σ horizontal cm | abs RMSE cm |")
    print("|---|---:|---:|---|---:|---|---:|---:|")
    for preset in a.presets.split(","):
        with tempfile.TemporaryDirectory() as tmp:
            graphs = []
            for seed in range(1, n + 1):
                run = os.path.join(tmp, "%s-%03d" % (preset, seed))
                subprocess.check_call([binary, "simulate", "--preset", preset, "--seed", str(seed), "--length-m", str(a.length_m), "-o", run], stdout=subprocess.DEVNULL)
                graphs.append(os.path.join(run, "graph.json"))
            out = subprocess.run([binary, "optimize", "--covariances", "--json", "-j", str(a.jobs), "-o", os.path.join(tmp, "out"), *graphs],
                                 capture_output=True, text=True)
            everything, middle, sigmas, rmse = [], [], [], []
            for line in out.stdout.splitlines():
                r = json.loads(line)
                if r.get("error"):
                    print("  %s failed: %s" % (r["run"], r["error"]), file=sys.stderr)
                    continue
                result = json.load(open(r["output"]))
                rmse.append(r["metrics"]["abs_rmse_cm"])
                sigmas.append(r["metrics"]["sigma_h_cm"])
                per = stalk_nees(binary, r["output"])
                everything += [s["nees"] for s in per if s["nees"] is not None]
                with_nees = [s for s in per if s["nees"] is not None]
                if with_nees:
                    middle.append(min(with_nees, key=lambda s: abs(s["along_m"]))["nees"])
        m_all, m_mid = statistics.mean(everything), statistics.mean(middle)
        print("| %s | %d | %.3f | %s | %.3f | %s | %.2f | %.2f |" % (
            preset, len(everything), m_all, "yes" if lo <= m_all <= hi else "no",
            m_mid, "yes" if lo <= m_mid <= hi else "no", statistics.median(sigmas), statistics.mean(rmse)))
        sys.stdout.flush()


def stalk_nees(binary, result):
    out = subprocess.check_output([binary, "eval", result, "--stalks", "-"], text=True)
    rows = []
    lines = out.strip().splitlines()
    header = lines[0].split(",")
    for line in lines[1:]:
        v = dict(zip(header, line.split(",")))
        rows.append({"along_m": float(v["along_m"]), "nees": float(v["nees"]) if v["nees"] else None})
    return rows


if __name__ == "__main__":
    main()
