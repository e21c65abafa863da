#!/usr/bin/env python3
"""Field-scale timing of the joint solve: a 30 m and a 300 m conventional row (seed 1, or --seeds),
`optimize --json` solve_seconds (the LM solve from the initializer's values; file I/O
and covariances excluded), --repeat runs each, alternating rows and linear solvers,
medians; with iterations and accuracy so the time is read beside what it bought.
Usage: python3 scripts/bench_long_row.py [--repeat 5] [--lengths 30,300] [--seeds 1,2,3]
       [--simulate-args "--odometry-scale 0.03"]
       [--optimize-args "--max-stalk-step 3 --relative-tolerance 1e-4"]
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
    a = ap.parse_args()
    binary = a.bin or subprocess.check_output([os.path.join(ROOT, "scripts/build.sh")], text=True).strip()
    tmp = tempfile.mkdtemp()
    lengths, linears, seeds = a.lengths.split(","), a.linear.split(","), a.seeds.split(",")
    print("conventional, median of %d alternating runs, %s; simulate %s; optimize %s" % (
        a.repeat, os.uname().nodename, a.simulate_args or "(defaults)", a.optimize_args or "(defaults)"))
    print("| seed | row | keyframes | stalks | linear solver | iterations | termination | median s | ε1 cm | ATE m |")
    print("|---:|---|---:|---:|---|---:|---|---:|---:|---:|")
    ratios = []
    for seed in seeds:
        runs = {}
        for length in lengths:
            run = os.path.join(tmp, "row-%s-%s" % (seed, length))
            sim = json.loads(subprocess.check_output([binary, "simulate", "--preset", "conventional", "--seed", seed, "--length-m", length, "-o", run, "--json", *a.simulate_args.split()]))
            runs[length] = (run, sim["build"])
        times = {(l, s): [] for l in lengths for s in linears}
        last = {}
        for _ in range(a.repeat):
            for length in lengths:
                for linear in linears:
                    run = runs[length][0]
                    out = subprocess.check_output([binary, "optimize", os.path.join(run, "graph.json"), "--linear", linear, "--json", *a.optimize_args.split(),
                                                   "-o", os.path.join(run, "joint-%s.result.json" % linear)])
                    r = json.loads(out)
                    times[(length, linear)].append(r["solve_seconds"])
                    last[(length, linear)] = r
        for length in lengths:
            for linear in linears:
                r = last[(length, linear)]
                b = runs[length][1]
                print("| %s | %s m | %d | %d | %s | %d | %s | %.3f | %.2f | %.3f |" % (
                    seed, length, b["keyframes"], b["stalks"], linear, r["iterations"], r["termination"],
                    statistics.median(times[(length, linear)]), r["metrics"]["eps1_cm"], r["metrics"]["ate_m"]))
        if len(lengths) == 2:
            for linear in linears:
                t0, t1 = (statistics.median(times[(l, linear)]) for l in lengths)
                ratios.append("seed %s, %s: t(%s m) / t(%s m) = %.1f" % (seed, linear, lengths[1], lengths[0], t1 / t0))
    print("\n".join(ratios))

if __name__ == "__main__":
    main()
