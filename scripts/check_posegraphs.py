#!/usr/bin/env python3
"""Correctness on every file in ../shared/data/posegraph, checked by GTSAM.

For each file: rowslam from the file's guess and from the chordal start, each result
written to g2o and re-scored by ../shared/bench/score_g2o.py (GTSAM's own cost of our
VERTEX lines). Checks, as the factor-graph issue states them:
  file init:    cost <= GTSAM 4.3 LM from the same start x (1 + 1e-6)
  chordal init: on needs_global_init files, cost <= best x (1 + 1e-6);
                elsewhere no higher than the file-init result x (1 + 1e-6) (both
                runs stop at the same minimum, each within the 1e-6 relative stopping
                tolerance, so their last digits differ either way).
Usage: .venv/bin/python scripts/check_posegraphs.py [--bin PATH] [FILES...]
"""
import argparse, glob, json, os, subprocess, sys, tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED = os.path.join(ROOT, "..", "shared")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=None)
    ap.add_argument("files", nargs="*")
    a = ap.parse_args()
    binary = a.bin or subprocess.check_output([os.path.join(ROOT, "scripts/build.sh")], text=True).strip()
    ref = json.load(open(os.path.join(SHARED, "bench/reference_costs.json")))
    files = a.files or sorted(glob.glob(os.path.join(SHARED, "data/posegraph/*.g2o")))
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
            scored = json.loads(subprocess.check_output([sys.executable, os.path.join(SHARED, "bench/score_g2o.py"), path, out]))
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
