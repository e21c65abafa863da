#!/usr/bin/env python3
"""Feature realism of a rendered run, checked with OpenCV as a vision frontend
would see it: SIFT on consecutive back-camera frames of RUN/bag, matches
cross-checked (mutual nearest neighbours), and the share of matches within 1 px
of the epipolar line of the true relative pose (truth.json `frames`, the
back camera's mount from the bag's /tf_static, K from its CameraInfo).

    scripts/check_render.py RUN [--camera back] [--pairs N] [--json]

Prints the per-pair medians; exits 1 if the bag cannot be read.
"""
import argparse
import json
import math
import os
import sys

import cv2
import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def quat_to_matrix(x, y, z, w):
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def pose(translation, rotation):
    t = np.eye(4)
    t[:3, :3] = rotation
    t[:3, 3] = translation
    return t


def read_bag(bag_dir, camera):
    mcaps = sorted(f for f in os.listdir(bag_dir) if f.endswith(".mcap"))
    if not mcaps:
        raise SystemExit(f"{bag_dir}: no .mcap file")
    frames, info, mount = {}, None, None
    color_topics = {f"/{camera}/color/image_raw/compressed", f"/{camera}/color/image_raw"}
    optical = f"{camera}_color_optical_frame"
    for name in mcaps:
        with open(os.path.join(bag_dir, name), "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _schema, channel, message, ros in reader.iter_decoded_messages():
                if channel.topic in color_topics:
                    if channel.topic.endswith("compressed"):
                        buf = np.frombuffer(bytes(ros.data), np.uint8)
                        img = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
                    else:
                        rgb = np.frombuffer(bytes(ros.data), np.uint8).reshape(ros.height, ros.width, 3)
                        img = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
                    frames[message.log_time] = img
                elif channel.topic == f"/{camera}/color/camera_info" and info is None:
                    info = np.array(ros.k, dtype=float).reshape(3, 3)
                elif channel.topic == "/tf_static":
                    for tf in ros.transforms:
                        if tf.child_frame_id == optical:
                            t, q = tf.transform.translation, tf.transform.rotation
                            mount = pose([t.x, t.y, t.z], quat_to_matrix(q.x, q.y, q.z, q.w))
    if info is None or mount is None:
        raise SystemExit(f"{bag_dir}: no camera_info or /tf_static for {camera}")
    return frames, info, mount


def skew(t):
    return np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    ap.add_argument("--camera", default="back")
    ap.add_argument("--pairs", type=int, default=40, help="frame pairs to check, spread over the run")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    with open(os.path.join(args.run, "truth.json")) as f:
        truth = json.load(f)
    body = {}
    for fr in truth.get("frames", []):
        p = fr["world_from_body"]
        w, x, y, z = p["quaternion"]
        body[fr["stamp_ns"]] = pose(p["translation"], quat_to_matrix(x, y, z, w))
    frames, k, mount = read_bag(os.path.join(args.run, "bag"), args.camera)
    stamps = sorted(s for s in frames if s in body)
    if len(stamps) < 2:
        raise SystemExit(f"{args.run}: fewer than two {args.camera} frames with true poses")
    step = max(1, (len(stamps) - 1) // args.pairs)
    pairs = [(stamps[i], stamps[i + 1]) for i in range(0, len(stamps) - 1, step)][: args.pairs]
    sift = cv2.SIFT_create()
    matcher = cv2.BFMatcher(cv2.NORM_L2, crossCheck=True)
    k_inv = np.linalg.inv(k)
    counts, shares = [], []
    for a, b in pairs:
        ka, da = sift.detectAndCompute(frames[a], None)
        kb, db = sift.detectAndCompute(frames[b], None)
        if da is None or db is None:
            counts.append(0)
            shares.append(0.0)
            continue
        matches = matcher.match(da, db)
        # x_a ~ R x_b + t with (R, t) = cam_a_from_cam_b; E = [t]x R, F = K^-T E K^-1.
        cam_a = body[a] @ mount
        cam_b = body[b] @ mount
        rel = np.linalg.inv(cam_a) @ cam_b
        e = skew(rel[:3, 3]) @ rel[:3, :3]
        fmat = k_inv.T @ e @ k_inv
        within = 0
        for m in matches:
            xa = np.array([*ka[m.queryIdx].pt, 1.0])
            xb = np.array([*kb[m.trainIdx].pt, 1.0])
            line = fmat @ xb
            dist = abs(xa @ line) / math.hypot(line[0], line[1])
            within += dist <= 1.0
        counts.append(len(matches))
        shares.append(within / len(matches) if matches else 0.0)
    result = {
        "camera": args.camera,
        "pairs": len(pairs),
        "median_cross_checked_matches": float(np.median(counts)),
        "median_share_within_1px": float(np.median(shares)),
        "min_cross_checked_matches": int(min(counts)),
        "opencv": cv2.__version__,
    }
    if args.json:
        print(json.dumps(result))
    else:
        print(
            f"{args.run}: {args.camera} camera, {len(pairs)} consecutive pairs: median "
            f"{result['median_cross_checked_matches']:.0f} cross-checked SIFT matches, "
            f"{100 * result['median_share_within_1px']:.1f} % within 1 px of the true epipolar line"
        )


if __name__ == "__main__":
    sys.exit(main())
