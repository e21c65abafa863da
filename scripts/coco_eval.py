#!/usr/bin/env python3
"""pycocotools' COCOeval on a truth file and a results list, as one JSON line:
{"ap", "ap50", "ap75", "ar100"} (fractions; stats[0], [1], [2], [8]).

    python scripts/coco_eval.py GT.json DETECTIONS.json

The reference `rowslam eval-detections` is checked against (tests/detector.rs).
"""
import contextlib
import io
import json
import sys

from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval


def main():
    gt_path, dt_path = sys.argv[1], sys.argv[2]
    with contextlib.redirect_stdout(io.StringIO()):
        gt = COCO(gt_path)
        dets = json.load(open(dt_path))
        dt = gt.loadRes(dets) if dets else COCO()
        e = COCOeval(gt, dt, "bbox")
        e.evaluate()
        e.accumulate()
        e.summarize()
    s = e.stats
    print(json.dumps({"ap": s[0], "ap50": s[1], "ap75": s[2], "ar100": s[8]}))


if __name__ == "__main__":
    main()
