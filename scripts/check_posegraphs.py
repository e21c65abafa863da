#!/usr/bin/env python3
"""Correctness on every pose graph of the public benchmark data, checked by GTSAM.

For each file in DATA/posegraph: rowslam from the file's guess and from the chordal
start, each result written to g2o and re-scored by BENCH/score_g2o.py (GTSAM's own
cost of our VERTEX lines; reference costs from BENCH/reference_costs.json). Checks,
as the factor-graph issue states them:
  file init:    cost <= GTSAM 4.3 LM from the same start x (1 + 1e-6)
  chordal init: on needs_global_init files, cost <= best x (1 + 1e-6);
                elsewhere no higher than the file-init result x (1 + 1e-6) (both
                runs stop at the same minimum, each within the 1e-6 relative stopping
                tolerance, so their last digits differ either way).
Usage: .venv/bin/python scripts/check_posegraphs.py [--data DIR] [--bench DIR] [--bin PATH] [FILES...]
  --data DIR   the public benchmark data (default: ../shared/data from the repository root)
  --bench DIR  the peer runners (default: bench/ beside DIR, i.e. ../shared/bench)
"""
import argparse, glob, json, os, subprocess, sys, tempfile
import benchdata
from benchdata import need_dir

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))



def main():
    ap = argparse.ArgumentParser(description="Correctness on every public pose graph, scored by GTSAM.")
    benchdata.add_options(ap, "posegraph/*.g2o", "score_g2o.py and reference_costs.json")
    ap.add_argument("--bin", default=None)
    ap.add_argument("files", nargs="*")
    a = ap.parse_args()
    if not a.files:
        need_dir(os.path.join(a.data, "posegraph"), "public pose graphs (posegraph/*.g2o)",
                 "give the benchmark data folder with --data DIR")
    bench = benchdata.bench_dir(a, "peer runners (score_g2o.py, reference_costs.json)")
    binary = a.bin or subprocess.check_output([os.path.join(ROOT, "scripts/build.sh")], text=True).strip()
    ref = json.load(open(os.path.join(bench, "reference_costs.json")))
    files = a.files or sorted(glob.glob(os.path.join(a.data, "posegraph/*.g2o")))
    tmp = tempfile.mkdtemp()
    failures = 0
    print("| file | init | rowslam (scored by GTSAM) | GTSAM LM | best | iterations | check |")
    print("|---|---|---|---|---|---|---|")
    for path in files:
        name = os.path.basename(path)
        r = ref[name]
        costs = {}
        for init in ["file", "chordal"]:
            out = os.path.join(tmp, name + "." + init)
            rec = json.loads(subprocess.check_output([binary, "g2o", "solve", path, "--init", init, "--json", "-o", out], stderr=subprocess.DEVNULL))
            scored = json.loads(subprocess.check_output([sys.executable, os.path.join(bench, "score_g2o.py"), path, out]))
            cost = scored["cost"]
            costs[init] = cost
            if abs(cost - rec["final_cost"]) > 1e-9 * max(cost, 1.0):
                verdict = "FAIL (self-reported %.9f)" % rec["final_cost"]
            elif init == "file":
                verdict = "ok" if cost <= r["gtsam_lm"] * (1 + 1e-6) else "FAIL"
            elif r.get("needs_global_init"):
                verdict = "ok" if cost <= r["best"] * (1 + 1e-6) else "FAIL"
            else:
                verdict = "ok" if cost <= costs["file"] * (1 + 1e-6) else "FAIL"
            failures += verdict != "ok"
            print("| %s | %s | %.9f | %.9f | %.9f | %d | %s |" % (name, init, cost, r["gtsam_lm"], r["best"], rec["iterations"], verdict))
    print("\n%d checks failed" % failures)
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
