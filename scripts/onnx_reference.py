#!/usr/bin/env python3
"""A second implementation of the detector's inference, for tests/detector.rs:
Python onnxruntime and numpy on one raw RGB8 frame, printing one JSON list of
{"bbox": [x0, y0, x1, y1], "score"} (frame pixels), highest score first.

    python scripts/onnx_reference.py MODEL.onnx FRAME.rgb WIDTH HEIGHT THRESHOLD [CLASS_ID]

Centre-net models (rowslam.format = centernet-ltrb): the frame must be the
input size times an integer, so the area resize is a block mean; peaks above
the threshold, at most 100, then greedy suppression at IoU 0.5. Faster R-CNN
exports: the model's own output for the class, above the threshold, at most
100, then the same suppression.
"""
import json
import sys

import numpy as np
import onnxruntime as ort


def nms(boxes, scores, max_iou=0.5):
    order = np.argsort(-scores, kind="stable")
    keep = []
    for i in order:
        ok = True
        for j in keep:
            w = max(0.0, min(boxes[i, 2], boxes[j, 2]) - max(boxes[i, 0], boxes[j, 0]))
            h = max(0.0, min(boxes[i, 3], boxes[j, 3]) - max(boxes[i, 1], boxes[j, 1]))
            inter = w * h
            area = lambda b: (b[2] - b[0]) * (b[3] - b[1])
            if inter / (area(boxes[i]) + area(boxes[j]) - inter) > max_iou:
                ok = False
                break
        if ok and boxes[i, 2] > boxes[i, 0] and boxes[i, 3] > boxes[i, 1]:
            keep.append(i)
    return keep


def main():
    model, frame, w, h, threshold = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5])
    class_id = int(sys.argv[6]) if len(sys.argv) > 6 else 1
    rgb = np.fromfile(frame, dtype=np.uint8).reshape(h, w, 3).astype(np.float64)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    s = ort.InferenceSession(model, opts, providers=["CPUExecutionProvider"])
    meta = s.get_modelmeta().custom_metadata_map
    if meta.get("rowslam.format") == "centernet-ltrb":
        iw, ih = int(meta["rowslam.input_width"]), int(meta["rowslam.input_height"])
        kx, ky = w // iw, h // ih
        assert kx * iw == w and ky * ih == h, "the frame must be a multiple of the input size"
        small = rgb.reshape(ih, ky, iw, kx, 3).mean(axis=(1, 3))
        small = np.floor(small + 0.5)  # rounded to 8 bits, halves up
        mean = np.array([float(v) for v in meta["rowslam.mean"].split(",")])
        std = np.array([float(v) for v in meta["rowslam.std"].split(",")])
        x = ((small * float(meta["rowslam.scale"]) - mean) / std).astype(np.float32).transpose(2, 0, 1)[None]
        scores, ltrb = s.run(["scores", "ltrb"], {s.get_inputs()[0].name: x})
        sc, d = scores[0, 0], ltrb[0]
        stride = float(meta["rowslam.stride"])
        flat = sc.reshape(-1)
        idx = np.nonzero(flat > threshold)[0]
        idx = idx[np.argsort(-flat[idx], kind="stable")][:100]
        r, c = idx // sc.shape[1], idx % sc.shape[1]
        cx, cy = stride * (c + 0.5), stride * (r + 0.5)
        l, t, rr, b = (d[k].reshape(-1)[idx].astype(np.float64) for k in range(4))
        boxes = np.stack([(cx - l) * kx, (cy - t) * ky, (cx + rr) * kx, (cy + b) * ky], 1)
        boxes = np.clip(boxes, 0, [w, h, w, h])
        scores = flat[idx].astype(np.float64)
    else:
        x = (rgb / 255.0).astype(np.float32).transpose(2, 0, 1)
        boxes, labels, scores = s.run(["boxes", "labels", "scores"], {s.get_inputs()[0].name: x})
        sel = (labels == class_id) & (scores > threshold)
        boxes = np.clip(boxes[sel].astype(np.float64), 0, [w, h, w, h])
        scores = scores[sel].astype(np.float64)
        order = np.argsort(-scores, kind="stable")[:100]
        boxes, scores = boxes[order], scores[order]
    keep = nms(boxes, scores)
    print(json.dumps([{"bbox": boxes[i].tolist(), "score": float(scores[i])} for i in keep]))


if __name__ == "__main__":
    main()
