#!/usr/bin/env python3
"""Bundle adjustment against Ceres 2.1, side by side, all on one thread: for each BAL
file rowslam's Schur path, rowslam's plain sparse Cholesky and Ceres SPARSE_SCHUR run
in turn, alternating, --repeat times each; medians are compared.

rowslam: `bal solve --json` solve_seconds (LM, Marquardt damping, file reading
excluded). Ceres: BENCH/ceres_bal.cc median_s (LM SPARSE_SCHUR, function
tolerance 1e-6), built here on first use (needs `apt-get install libceres-dev`).
FILES default to the two BAL problems in DATA/bal.
Usage: python3 scripts/bench_bal.py [--repeat 5] [--data DIR] [--bench DIR] [FILES...]
  --data DIR   the public benchmark data (default: ../shared/data from the repository root)
  --bench DIR  the peer runners (default: bench/ beside DIR, i.e. ../shared/bench)
"""
import argparse, json, os, statistics, subprocess, sys
import benchdata
from benchdata import need_dir

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# Published Ceres optima (BENCH/README.md).
CERES_COST = {"problem-49-7776-pre.txt": 13344.32, "problem-21-11315-pre.txt": 30378.65}



def ceres_binary(bench):
    out = os.path.join(os.path.expanduser("~"), ".cache", "rowslam-bench", "ceres_bal")
    src = os.path.join(bench, "ceres_bal.cc")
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
    ap = argparse.ArgumentParser(description="Bundle adjustment against Ceres 2.1, side by side.")
    ap.add_argument("--repeat", type=int, default=5)
    benchdata.add_options(ap, "bal/problem-*.txt", "ceres_bal.cc")
    ap.add_argument("--bin", default=None)
    ap.add_argument("files", nargs="*")
    a = ap.parse_args()
    if not a.files:
        need_dir(os.path.join(a.data, "bal"), "public BAL problems (bal/problem-*.txt)",
                 "give the benchmark data folder with --data DIR")
    bench = benchdata.bench_dir(a, "peer runners (ceres_bal.cc)")
    binary = a.bin or subprocess.check_output([os.path.join(ROOT, "scripts/build.sh")], text=True).strip()
    ceres = ceres_binary(bench)
    files = a.files or [os.path.join(a.data, "bal", n) for n in CERES_COST]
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
