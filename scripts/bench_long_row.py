#!/usr/bin/env python3
"""Field-scale timing of the joint solve: a 30 m and a 300 m conventional row (seed 1, or --seeds),
`optimize --json` solve_seconds (the LM solve from the initializer's values; file I/O
and covariances excluded), --repeat runs each, alternating rows, linear solvers and
--variants, medians; with iterations, linear solves and accuracy so the time is read
beside what it bought.
Usage: python3 scripts/bench_long_row.py [--repeat 5] [--lengths 30,300] [--seeds 1,2,3]
       [--simulate-args "--odometry-scale 0.03"]
       [--optimize-args "--max-stalk-step 3 --relative-tolerance 1e-4"]
       [--variants "--stalk-retraction carried;--stalk-retraction linear"]
       [--simulate-variants "--cut-boxes uncut-edge;--cut-boxes centre"]
"""
import argparse, json, os, statistics, subprocess, tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--lengths", default="30,300")
    ap.add_argument("--linear", default="cholesky,schur")
    ap.add_argument("--seeds", default="1", help="simulator seeds, e.g. 1,2,3 (each gets its own rows)")
    ap.add_argument("--bin", default=None)
    ap.add_argument("--simulate-args", default="", help="extra `simulate` flags, e.g. --odometry-scale 0.03")
    ap.add_argument("--optimize-args", default="", help="extra `optimize` flags, e.g. --max-stalk-step 3")
    ap.add_argument("--simulate-variants", default="", help="';'-separated `simulate` flag sets, each row simulated "
                    "with each and solved alternately, e.g. '--cut-boxes uncut-edge;--cut-boxes centre'")
    ap.add_argument("--variants", default="", help="';'-separated `optimize` flag sets run side by side, e.g. "
                    "'--stalk-frame host;--stalk-frame world'")
    a = ap.parse_args()
    binary = a.bin or subprocess.check_output([os.path.join(ROOT, "scripts/build.sh")], text=True).strip()
    tmp = tempfile.mkdtemp()
    lengths, linears, seeds = a.lengths.split(","), a.linear.split(","), a.seeds.split(",")
    variants = [v.strip() for v in a.variants.split(";")] if a.variants else [""]
    sim_variants = [v.strip() for v in a.simulate_variants.split(";")] if a.simulate_variants else [""]
    print("conventional, median of %d alternating runs, %s; simulate %s; optimize %s" % (
        a.repeat, os.uname().nodename, a.simulate_args or "(defaults)", a.optimize_args or "(defaults)"))
    print("| seed | row | keyframes | stalks | linear solver | variant | iterations | linear solves | termination | median s | ε1 cm | ATE m |")
    print("|---:|---|---:|---:|---|---|---:|---:|---|---:|---:|---:|")
    label = lambda sv, v: " / ".join(x for x in (sv, v) if x) or "default"
    ratios = []
    for seed in seeds:
        runs = {}
        for length in lengths:
            for n, sv in enumerate(sim_variants):
                run = os.path.join(tmp, "row-%s-%s-%d" % (seed, length, n))
                sim = json.loads(subprocess.check_output([binary, "simulate", "--preset", "conventional", "--seed", seed, "--length-m", length,
                                                          "-o", run, "--json", *a.simulate_args.split(), *sv.split()]))
                runs[(length, sv)] = (run, sim["build"])
        keys = [(l, s, sv, v) for l in lengths for s in linears for sv in sim_variants for v in variants]
        times = {k: [] for k in keys}
        last = {}
        for _ in range(a.repeat):
            for k in keys:
                (length, linear, sv, variant) = k
                run = runs[(length, sv)][0]
                result = os.path.join(run, "joint-%s.result.json" % linear)
                out = subprocess.check_output([binary, "optimize", os.path.join(run, "graph.json"), "--linear", linear, "--json",
                                               *a.optimize_args.split(), *variant.split(), "-o", result])
                r = json.loads(out)
                r["linear_solves"] = json.load(open(result))["solve"]["linear_solves"]
                times[k].append(r["solve_seconds"])
                last[k] = r
        for k in keys:
            (length, linear, sv, variant), r, b = k, last[k], runs[(k[0], k[2])][1]
            print("| %s | %s m | %d | %d | %s | %s | %d | %d | %s | %.3f | %.2f | %.3f |" % (
                seed, length, b["keyframes"], b["stalks"], linear, label(sv, variant), r["iterations"], r["linear_solves"],
                r["termination"], statistics.median(times[k]), r["metrics"]["eps1_cm"], r["metrics"]["ate_m"]))
        if len(lengths) == 2:
            for linear in linears:
                for sv in sim_variants:
                    for variant in variants:
                        t0, t1 = (statistics.median(times[(l, linear, sv, variant)]) for l in lengths)
                        ratios.append("seed %s, %s, %s: t(%s m) / t(%s m) = %.1f" % (
                            seed, linear, label(sv, variant), lengths[1], lengths[0], t1 / t0))
    print("\n".join(ratios))

if __name__ == "__main__":
    main()
