#!/usr/bin/env python3
"""The corn-row study of issue 3: paper vs joint over seeds and presets, the
ablation table, and the false-positive robustness check. Every number it prints
comes from `rowslam simulate` + `rowslam ablate --json` (or `optimize`/`eval`).

Usage: python3 scripts/corn_study.py [--seeds 5] [--length-m 30] [--out out/study]
           [--presets conventional,organic,windy] [--set KEY=VALUE ...]
           [--simulate-args "--cut-boxes centre"] [--skip-robustness] [--skip-ablation]
Writes OUT/study.json and prints Markdown tables.
"""
import argparse, json, os, statistics, subprocess, sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
KEYS = ["eps1_cm", "eps2_px", "abs_mean_cm", "abs_rmse_cm", "recall", "precision", "duplicates",
        "count_error", "ate_m", "solve_seconds"]


def sh(binary, *args):
    out = subprocess.run([binary, *args], capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit("rowslam %s failed:\n%s" % (" ".join(args), out.stderr))
    return out.stdout


def simulate(binary, out, preset, seed, length, sets=(), extra=()):
    run = os.path.join(out, "%s-%d%s" % (preset, seed, "-" + "-".join(s.replace("=", "") for s in sets) if sets else ""))
    args = ["simulate", "--preset", preset, "--seed", str(seed), "--length-m", str(length), "-o", run, "--force", "--json"]
    for s in sets:
        args += ["--set", s]
    sh(binary, *args, *extra)
    return os.path.join(run, "graph.json")


def ablate(binary, graph, kernels=(), full=True):
    args = ["ablate", graph, "--json"]
    for k in kernels:
        args += ["--kernel", k]
    rows = json.loads(sh(binary, *args))
    return rows if full else [r for r in rows if r["name"] in ("paper", "joint")]


def mean(v):
    v = [x for x in v if x is not None]
    return statistics.fmean(v) if v else float("nan")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--length-m", type=float, default=30.0)
    ap.add_argument("--presets", default="conventional,organic,windy")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "study"))
    ap.add_argument("--bin", default=None)
    ap.add_argument("--set", action="append", default=[], help="scenario override for every run")
    ap.add_argument("--simulate-args", default="", help="extra `simulate` flags, e.g. '--cut-boxes centre'")
    ap.add_argument("--skip-robustness", action="store_true")
    ap.add_argument("--skip-ablation", action="store_true")
    a = ap.parse_args()
    binary = a.bin or subprocess.check_output([os.path.join(ROOT, "scripts/build.sh")], text=True).strip()
    os.makedirs(a.out, exist_ok=True)
    seeds = list(range(1, a.seeds + 1))
    study = {"seeds": seeds, "length_m": a.length_m, "presets": {}, "robustness": {}}

    print("## Paper vs joint, %g m rows, seeds %s%s (means over seeds; improvement = mean of per-seed improvements)\n" % (a.length_m, seeds, " with " + " ".join(a.set) if a.set else ""))
    print("| preset | paper ε1 cm | joint ε1 cm | ε1 improvement | paper abs RMSE cm | joint abs RMSE cm | RMSE improvement | paper ε2 px | joint ε2 px | joint recall | joint precision |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    ablation = {}
    for preset in a.presets.split(","):
        per_seed = []
        for seed in seeds:
            rows = ablate(binary, simulate(binary, a.out, preset, seed, a.length_m, a.set, a.simulate_args.split()), full=not a.skip_ablation)
            by = {r["name"]: r for r in rows}
            per_seed.append({"seed": seed, "rows": rows})
            for r in rows:
                ablation.setdefault(preset, {}).setdefault(r["name"], []).append(r)
            _ = by
        imp = lambda key: mean([1 - {r["name"]: r for r in s["rows"]}["joint"][key] / {r["name"]: r for r in s["rows"]}["paper"][key] for s in per_seed])
        m = lambda name, key: mean([{r["name"]: r for r in s["rows"]}[name].get(key) for s in per_seed])
        study["presets"][preset] = {"per_seed": per_seed, "eps1_improvement": imp("eps1_cm"), "rmse_improvement": imp("abs_rmse_cm")}
        print("| %s | %.2f | %.2f | %.0f %% | %.2f | %.2f | %.0f %% | %.2f | %.2f | %.3f | %.3f |" % (
            preset, m("paper", "eps1_cm"), m("joint", "eps1_cm"), 100 * imp("eps1_cm"),
            m("paper", "abs_rmse_cm"), m("joint", "abs_rmse_cm"), 100 * imp("abs_rmse_cm"),
            m("paper", "eps2_px"), m("joint", "eps2_px"), m("joint", "recall"), m("joint", "precision")))
    print("\nCalibration against the paper's Table III (real fields): paper ε1 conventional 1.8 cm, organic 3.5 cm.\n")

    if not a.skip_ablation:
        for preset, rows in ablation.items():
            print("### Ablation, %s (means over %d seeds)\n" % (preset, len(seeds)))
            print("| configuration | " + " | ".join(KEYS) + " | failed runs |")
            print("|---|" + "---:|" * (len(KEYS) + 1))
            for name, rs in rows.items():
                ok = [r for r in rs if "error" not in r]
                cells = ["%.3f" % mean([r.get(k) for r in ok]) if ok else "–" for k in KEYS]
                print("| %s | %s | %d |" % (name, " | ".join(cells), len(rs) - len(ok)))
            print()
        study["ablation"] = ablation

    if not a.skip_robustness:
        print("### Robustness: organic, false positives at 30 %% of detections (joint ε1 cm, means over seeds)\n")
        fp30 = ["detector.weed_track_rate=0.15", "detector.mis_association_rate=0.15"]
        fp0 = ["detector.weed_track_rate=0.0", "detector.mis_association_rate=0.0"]
        res = {"clean": [], "fp30_kernels": [], "fp30_no_kernel": [], "fp30_paper": []}
        for seed in seeds:
            clean = ablate(binary, simulate(binary, a.out, "organic", seed, a.length_m, a.set + fp0), full=False)
            g30 = simulate(binary, a.out, "organic", seed, a.length_m, a.set + fp30)
            k30 = ablate(binary, g30, full=False)
            n30 = ablate(binary, g30, ["stalk_detection=none", "sfm_distance=none"], full=False)
            pick = lambda rows, name: {r["name"]: r for r in rows}[name]
            res["clean"].append(pick(clean, "joint")["eps1_cm"])
            res["fp30_kernels"].append(pick(k30, "joint")["eps1_cm"])
            res["fp30_no_kernel"].append(pick(n30, "joint")["eps1_cm"])
            res["fp30_paper"].append(pick(k30, "paper")["eps1_cm"])
        study["robustness"] = res
        print("| run | ε1 cm per seed | mean |\n|---|---|---:|")
        for k, v in res.items():
            print("| %s | %s | %.2f |" % (k, ", ".join("%.2f" % x for x in v), mean(v)))
        print("\nratio fp30 with kernels / clean = %.2f (must be ≤ 1.2)" % (mean(res["fp30_kernels"]) / mean(res["clean"])))
    json.dump(study, open(os.path.join(a.out, "study.json"), "w"), indent=1)


if __name__ == "__main__":
    main()
