#!/usr/bin/env python3
"""Bundle adjustment against Ceres 2.1, side by side, all on one thread: for each BAL
file rowslam's Schur path, rowslam's plain sparse Cholesky and Ceres SPARSE_SCHUR run
in turn, alternating, --repeat times each; medians are compared.

rowslam: `bal solve --json` solve_seconds (LM, Marquardt damping, file reading
excluded). Ceres: ../shared/bench/ceres_bal.cc median_s (LM SPARSE_SCHUR, function
tolerance 1e-6), built here on first use (needs `apt-get install libceres-dev`).
Usage: python3 scripts/bench_bal.py [--repeat 5] [FILES...]
"""
import argparse, json, os, statistics, subprocess, sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED = os.path.join(ROOT, "..", "shared")
# Published Ceres optima (../shared/bench/README.md).
CERES_COST = {"problem-49-7776-pre.txt": 13344.32, "problem-21-11315-pre.txt": 30378.65}


def ceres_binary():
    out = os.path.join(os.path.expanduser("~"), ".cache", "rowslam-bench", "ceres_bal")
    src = os.path.join(SHARED, "bench", "ceres_bal.cc")
    if not os.path.exists(out) or os.path.getmtime(out) < os.path.getmtime(src):
        os.makedirs(os.path.dirname(out), exist_ok=True)
        try:
            eigen = subprocess.check_output(["pkg-config", "--cflags", "eigen3"], text=True).split()
            subprocess.check_call(["g++", "-O2", "-std=c++17", *eigen, src, "-o", out, "-lceres", "-lglog", "-lgflags"])
        except (OSError, subprocess.CalledProcessError) as e:
            sys.exit("bench_bal.py: cannot build the Ceres runner %s (%s); install Ceres with "
                     "`apt-get install libceres-dev`" % (src, e))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--bin", default=None)
    ap.add_argument("files", nargs="*")
    a = ap.parse_args()
    binary = a.bin or subprocess.check_output([os.path.join(ROOT, "scripts/build.sh")], text=True).strip()
    ceres = ceres_binary()
    files = a.files or [os.path.join(SHARED, "data/bal", n) for n in CERES_COST]
    print("1 thread each, median of %d alternating runs, %s" % (a.repeat, os.uname().nodename))
    print("| file | solver | final cost | iterations | median s | / Ceres | cost ≤ Ceres·(1+1e-6) |")
    print("|---|---|---:|---:|---:|---:|---|")
    for path in files:
        name = os.path.basename(path)
        runs = {"rowslam schur": [], "rowslam cholesky": [], "ceres sparse_schur": []}
        info = {}
        for _ in range(a.repeat):
            for linear in ["schur", "cholesky"]:
                r = json.loads(subprocess.check_output([binary, "bal", "solve", path, "--linear", linear, "--json"]))
                runs["rowslam " + linear].append(r["solve_seconds"])
                info["rowslam " + linear] = (r["final_cost"], r["iterations"])
            c = json.loads(subprocess.check_output([ceres, path, "sparse_schur", "1"], stderr=subprocess.DEVNULL, text=True))
            runs["ceres sparse_schur"].append(c["median_s"])
            info["ceres sparse_schur"] = (c["final_cost"], c["iterations"])
        ceres_s = statistics.median(runs["ceres sparse_schur"])
        reference = CERES_COST.get(name, info["ceres sparse_schur"][0])
        for solver, times in runs.items():
            cost, its = info[solver]
            m = statistics.median(times)
            ok = "yes" if cost <= reference * (1 + 1e-6) else "NO"
            print("| %s | %s | %.4f | %d | %.3f | %.2f | %s |" % (name, solver, cost, its, m, m / ceres_s, ok))
        sys.stdout.flush()


if __name__ == "__main__":
    main()
