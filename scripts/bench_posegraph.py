#!/usr/bin/env python3
"""Speed against GTSAM 4.3, side by side: for each file the two solvers run in turn,
alternating, --repeat times each, and the medians are compared.

rowslam: `g2o solve --json` solve_seconds (initialization included, file reading
excluded), LM from the file's guess, or from the chordal start on the
needs_global_init files. GTSAM: BENCH/gtsam_g2o.py median_s of `lm`, or
of `init-lm` (InitializePose3 + LM) on those files. GTSAM's wheel runs on one thread.
FILES are names in DATA/posegraph without `.g2o` (default: the nine below).
Usage: .venv/bin/python scripts/bench_posegraph.py [--repeat 5] [--threads 1]
       [--data DIR] [--bench DIR] [FILES...]
  --data DIR   the public benchmark data (default: ../shared/data from the repository root)
  --bench DIR  the peer runners (default: bench/ beside DIR, i.e. ../shared/bench)
"""
import argparse, json, os, statistics, subprocess, sys
import benchdata
from benchdata import need_dir

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT = ["sphere2500", "parking-garage", "torus3D", "sphere_bignoise_vertex3", "cubicle",
           "smallGrid3D", "tinyGrid3D", "input_M3500_g2o", "city10000"]



def main():
    ap = argparse.ArgumentParser(description="Pose-graph speed against GTSAM 4.3, side by side.")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1)
    benchdata.add_options(ap, "posegraph/*.g2o", "gtsam_g2o.py and reference_costs.json")
    ap.add_argument("--bin", default=None)
    ap.add_argument("files", nargs="*")
    a = ap.parse_args()
    posegraphs = need_dir(os.path.join(a.data, "posegraph"), "public pose graphs (posegraph/*.g2o)",
                          "give the benchmark data folder with --data DIR")
    bench = benchdata.bench_dir(a, "peer runners (gtsam_g2o.py, reference_costs.json)")
    binary = a.bin or subprocess.check_output([os.path.join(ROOT, "scripts/build.sh")], text=True).strip()
    ref = json.load(open(os.path.join(bench, "reference_costs.json")))
    names = a.files or DEFAULT
    print("rowslam --threads %d, GTSAM 4.3.0 wheel (1 thread), median of %d alternating runs each, %s"
          % (a.threads, a.repeat, os.uname().nodename))
    print("| file | start | rowslam cost | GTSAM cost | rowslam s | GTSAM s | ratio | equal cost |")
    print("|---|---|---|---|---|---|---|---|")
    for n in names:
        path = os.path.join(posegraphs, n + ".g2o")
        glob_init = ref[n + ".g2o"].get("needs_global_init", False)
        init, method = ("chordal", "init-lm") if glob_init else ("file", "lm")
        ours, theirs, oc, tc = [], [], None, None
        for _ in range(a.repeat):
            r = json.loads(subprocess.check_output([binary, "g2o", "solve", path, "--init", init, "--threads", str(a.threads), "--json"], stderr=subprocess.DEVNULL))
            ours.append(r["solve_seconds"]); oc = r["final_cost"]
            g = subprocess.check_output([sys.executable, os.path.join(bench, "gtsam_g2o.py"), path, "--repeat", "1", "--methods", method], text=True)
            g = json.loads(g.strip().splitlines()[-1])
            theirs.append(g["median_s"]); tc = g["final_cost"]
        mo, mt = statistics.median(ours), statistics.median(theirs)
        print("| %s | %s | %.6f | %.6f | %.3f | %.3f | %.2f | %s |" % (n, init, oc, tc, mo, mt, mo / mt, "yes" if oc <= tc * (1 + 1e-6) else "NO"))
        sys.stdout.flush()


if __name__ == "__main__":
    main()
