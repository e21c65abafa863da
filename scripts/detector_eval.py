#!/usr/bin/env python3
"""Scores the shipped stalk detector on freshly rendered rows (seeds it was
never trained on: scripts/make_detector_data.sh uses 1001-1003), as Table II of
the paper is scored: COCO AP, AP50, AP75 (and AR100), pooled over the seeds of
each preset and growth stage, by rowslam eval-detections and by pycocotools.

    python3 scripts/detector_eval.py --seeds 1 2 3 [--presets conventional organic windy]
        [--stages 8] [--model M.onnx] [--out out/detector-eval] [--json]

Each run: `rowslam simulate --preset P --seed S --length-m 10 --render --fps 10
--set render.growth_stage=V --export-coco`, then `rowslam detect RUN -o`. The
bags are deleted after detection (≈ 350 MB each); the COCO sets stay.
"""
import argparse
import contextlib
import io
import json
import os
import shutil
import subprocess
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")


def binary():
    return subprocess.run(["bash", os.path.join(ROOT, "scripts", "build.sh")], check=True,
                          capture_output=True, text=True).stdout.strip()


def run_one(bin_, preset, seed, stage, model, out):
    name = f"{preset}-v{stage}-{seed}"
    coco = os.path.join(out, name, "coco")
    dets = os.path.join(out, name, "detections.json")
    if not (os.path.exists(dets) and os.path.exists(os.path.join(coco, "annotations.json"))):
        run = os.path.join(out, name, "run")
        subprocess.run([bin_, "simulate", "--preset", preset, "--seed", str(seed), "--length-m", "10",
                        "--set", f"render.growth_stage={stage}", "--render", "--fps", "10",
                        "--export-coco", coco, "--force", "-o", run], check=True, capture_output=True)
        subprocess.run([bin_, "detect", run, "--model", model, "-o", dets], check=True, capture_output=True)
        shutil.rmtree(os.path.join(run, "bag"), ignore_errors=True)
    return coco, dets


def merge(pairs, path_gt, path_dt):
    """One COCO set of several runs' frames (ids offset per run)."""
    gt = {"images": [], "annotations": [], "categories": None}
    dt = []
    img_off = ann_off = 0
    for coco, dets in pairs:
        g = json.load(open(os.path.join(coco, "annotations.json")))
        gt["categories"] = g["categories"]
        gt["images"] += [{**im, "id": im["id"] + img_off} for im in g["images"]]
        gt["annotations"] += [{**a, "id": a["id"] + ann_off, "image_id": a["image_id"] + img_off}
                              for a in g["annotations"]]
        dt += [{**d, "image_id": d["image_id"] + img_off} for d in json.load(open(dets))]
        img_off += max(im["id"] for im in g["images"])
        ann_off += max([a["id"] for a in g["annotations"]] or [0])
    json.dump(gt, open(path_gt, "w"))
    json.dump(dt, open(path_dt, "w"))


def pycocotools(path_gt, path_dt):
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    with contextlib.redirect_stdout(io.StringIO()):
        gt = COCO(path_gt)
        e = COCOeval(gt, gt.loadRes(path_dt), "bbox")
        e.evaluate()
        e.accumulate()
        e.summarize()
    return {"ap": e.stats[0], "ap50": e.stats[1], "ap75": e.stats[2], "ar100": e.stats[8]}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, nargs="+", required=True)
    ap.add_argument("--presets", nargs="+", default=["conventional", "organic", "windy"])
    ap.add_argument("--stages", type=int, nargs="+", default=[8])
    ap.add_argument("--model", default=os.path.join(ROOT, "datasets", "models", "stalk_detector.onnx"))
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "detector-eval"))
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if any(1001 <= s <= 1003 for s in args.seeds):
        sys.exit("seeds 1001-1003 are the training and validation seeds")
    bin_ = binary()
    os.makedirs(args.out, exist_ok=True)
    rows = []
    for preset in args.presets:
        for stage in args.stages:
            pairs = [run_one(bin_, preset, s, stage, args.model, args.out) for s in args.seeds]
            gt_path = os.path.join(args.out, f"{preset}-v{stage}.gt.json")
            dt_path = os.path.join(args.out, f"{preset}-v{stage}.dt.json")
            merge(pairs, gt_path, dt_path)
            ours = json.loads(subprocess.run([bin_, "eval-detections", gt_path, dt_path, "--json"], check=True,
                                             capture_output=True, text=True).stdout)
            ref = pycocotools(gt_path, dt_path)
            rows.append({"preset": preset, "stage": stage, "seeds": args.seeds, "rowslam": ours, "pycocotools": ref})
            if args.json:
                print(json.dumps(rows[-1]), flush=True)
    if not args.json:
        print("| preset | stage | frames | boxes (crowd) | AP | AP50 | AP75 | AR100 | pycocotools AP / AP50 / AP75 |")
        print("|---|---|---:|---:|---:|---:|---:|---:|---|")
        for r in rows:
            o, p = r["rowslam"], r["pycocotools"]
            print(f"| {r['preset']} | V{r['stage']} | {o['images']} | {o['truth_boxes']} ({o['crowd_boxes']}) | "
                  f"{o['ap']:.3f} | {o['ap50']:.3f} | {o['ap75']:.3f} | {o['ar100']:.3f} | "
                  f"{p['ap']:.3f} / {p['ap50']:.3f} / {p['ap75']:.3f} |")


if __name__ == "__main__":
    main()
