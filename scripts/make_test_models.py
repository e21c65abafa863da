#!/usr/bin/env python3
"""Writes the small ONNX models tests/detector.rs loads (tests/data/models/):

- faster_rcnn_tiny.onnx: a torchvision FasterRCNN (2 classes, background and stalk) with a tiny
  random-weight backbone, exported as DEPS.md says the paper's detector is
  (legacy exporter, opset 17, input `image` 3xHxW, outputs boxes, labels,
  scores), so the Faster R-CNN signature is tested without a 76 MB file;
- wrong_input.onnx: an int64 1-D input, no detector at all;
- centernet_no_metadata.onnx: the centre-net outputs without the rowslam.*
  metadata that says how to feed it.

    python scripts/make_test_models.py      (torch 2.15 + torchvision 0.29, onnx)
    python scripts/make_test_models.py --paper-model [PATH]   (the benchmark's peer)
"""
import os

import onnx
import torch
import torchvision
from onnx import TensorProto, helper
from torchvision.models.detection import FasterRCNN
from torchvision.models.detection.faster_rcnn import FastRCNNPredictor, TwoMLPHead
from torchvision.models.detection.rpn import AnchorGenerator
from torchvision.ops import MultiScaleRoIAlign

OUT = os.path.join(os.path.dirname(__file__), "..", "tests", "data", "models")


def faster_rcnn():
    torch.manual_seed(0)
    backbone = torch.nn.Sequential(
        torch.nn.Conv2d(3, 8, 3, stride=4, padding=1), torch.nn.ReLU(),
        torch.nn.Conv2d(8, 8, 3, stride=4, padding=1), torch.nn.ReLU(),
    )
    backbone.out_channels = 8
    model = FasterRCNN(
        backbone,
        min_size=240,
        max_size=320,
        rpn_anchor_generator=AnchorGenerator(sizes=((32, 64, 128),), aspect_ratios=((0.25, 0.5, 1.0),)),
        box_roi_pool=MultiScaleRoIAlign(featmap_names=["0"], output_size=7, sampling_ratio=2),
        box_head=TwoMLPHead(8 * 7 * 7, 32),
        box_predictor=FastRCNNPredictor(32, 2),
        rpn_pre_nms_top_n_test=50,
        rpn_post_nms_top_n_test=20,
        box_score_thresh=0.0,
        box_detections_per_img=20,
    )
    model.eval()
    path = os.path.join(OUT, "faster_rcnn_tiny.onnx")
    torch.onnx.export(model, ([torch.rand(3, 240, 320)],), path, opset_version=17, input_names=["image"],
                      output_names=["boxes", "labels", "scores"], dynamic_axes={"image": {1: "H", 2: "W"}},
                      dynamo=False)
    m = onnx.load(path)
    onnx.checker.check_model(m)


def wrong_input():
    x = helper.make_tensor_value_info("x", TensorProto.INT64, [4])
    y = helper.make_tensor_value_info("y", TensorProto.INT64, [4])
    g = helper.make_graph([helper.make_node("Identity", ["x"], ["y"])], "wrong_input", [x], [y])
    m = helper.make_model(g, opset_imports=[helper.make_opsetid("", 17)])
    m.ir_version = 8
    onnx.checker.check_model(m)
    onnx.save(m, os.path.join(OUT, "wrong_input.onnx"))


def centernet_no_metadata():
    image = helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, 8, 8])
    scores = helper.make_tensor_value_info("scores", TensorProto.FLOAT, [1, 1, 2, 2])
    ltrb = helper.make_tensor_value_info("ltrb", TensorProto.FLOAT, [1, 4, 2, 2])
    nodes = [
        helper.make_node("AveragePool", ["image"], ["pooled"], kernel_shape=[4, 4], strides=[4, 4]),
        helper.make_node("ReduceMean", ["pooled"], ["scores"], keepdims=1, axes=[1]),
        helper.make_node("Concat", ["scores", "scores", "scores", "scores"], ["ltrb"], axis=1),
    ]
    g = helper.make_graph(nodes, "centernet_no_metadata", [image], [scores, ltrb])
    m = helper.make_model(g, opset_imports=[helper.make_opsetid("", 17)])
    m.ir_version = 8
    onnx.checker.check_model(m)
    onnx.save(m, os.path.join(OUT, "centernet_no_metadata.onnx"))


def paper_model(path):
    """torchvision's Faster R-CNN MobileNetV3-Large FPN (random weights; no
    pretrained ones are reachable here), for the speed benchmark only: 76 MB."""
    from torchvision.models.detection import fasterrcnn_mobilenet_v3_large_fpn

    torch.manual_seed(0)
    model = fasterrcnn_mobilenet_v3_large_fpn(weights=None, weights_backbone=None, num_classes=2)
    model.eval()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    torch.onnx.export(model, ([torch.rand(3, 480, 640)],), path, opset_version=17, input_names=["image"],
                      output_names=["boxes", "labels", "scores"], dynamic_axes={"image": {1: "H", 2: "W"}},
                      dynamo=False)
    print(path, os.path.getsize(path), "bytes")


if __name__ == "__main__":
    import sys

    if len(sys.argv) > 1 and sys.argv[1] == "--paper-model":
        target = os.environ.get("CARGO_TARGET_DIR", os.path.join(os.path.dirname(__file__), "..", "target"))
        paper_model(sys.argv[2] if len(sys.argv) > 2 else
                    os.path.join(target, "bench-runs", "fasterrcnn_mobilenet_v3_large_fpn.onnx"))
        sys.exit(0)
    os.makedirs(OUT, exist_ok=True)
    faster_rcnn()
    wrong_input()
    centernet_no_metadata()
    for f in sorted(os.listdir(OUT)):
        print(f, os.path.getsize(os.path.join(OUT, f)), "bytes")
