#!/usr/bin/env python3
"""A contact sheet of rendered runs, read back from their bags: per run one row
of front, side and back colour and the front depth (colour-mapped, holes black),
at the frame nearest --time seconds into the run; truth boxes drawn on the side
frame with --boxes.

    scripts/contact_sheet.py RUN [RUN ...] -o sheet.png [--time 3] [--width 320]
"""
import argparse
import os

import cv2
import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def frames_at(bag_dir, t_rel):
    wanted = {}
    first = None
    mcaps = sorted(f for f in os.listdir(bag_dir) if f.endswith(".mcap"))
    msgs = []
    for name in mcaps:
        with open(os.path.join(bag_dir, name), "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _s, channel, message, ros in reader.iter_decoded_messages():
                if first is None or message.log_time < first:
                    first = message.log_time
                if "image_raw" in channel.topic or channel.topic.startswith("/truth/"):
                    msgs.append((channel.topic, message.log_time, ros))
    target = first + int(t_rel * 1e9)
    best = {}
    for topic, t, ros in msgs:
        if topic not in best or abs(t - target) < abs(best[topic][0] - target):
            best[topic] = (t, ros)
    for topic, (t, ros) in best.items():
        wanted[topic] = ros
    return wanted


def decode(ros, depth=False):
    data = np.frombuffer(bytes(ros.data), np.uint8)
    if hasattr(ros, "format") and ros.format:
        if depth:
            return cv2.imdecode(data[12:], cv2.IMREAD_UNCHANGED)
        return cv2.imdecode(data, cv2.IMREAD_COLOR)
    if depth:
        return data.view("<u2").reshape(ros.height, ros.width)
    return cv2.cvtColor(data.reshape(ros.height, ros.width, 3), cv2.COLOR_RGB2BGR)


def topic(frames, camera, what):
    for suffix in ["", "/compressed", "/compressedDepth"]:
        name = "/%s/%s/image_raw%s" % (camera, what, suffix)
        if name in frames:
            return frames[name]
    raise SystemExit("no %s %s frames" % (camera, what))


def label(img, text):
    cv2.putText(img, text, (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, text, (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+")
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("--time", type=float, default=3.0)
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--boxes", action="store_true")
    a = ap.parse_args()
    rows = []
    for run in a.runs:
        frames = frames_at(os.path.join(run, "bag"), a.time)
        name = os.path.basename(os.path.normpath(run))
        tiles = []
        for camera in ["front", "side", "back"]:
            img = decode(topic(frames, camera, "color"))
            if camera == "side" and a.boxes and "/truth/side/detections" in frames:
                for d in frames["/truth/side/detections"].detections:
                    c, s = d.bbox.center.position, d.bbox
                    p0 = (int(c.x - s.size_x / 2), int(c.y - s.size_y / 2))
                    p1 = (int(c.x + s.size_x / 2), int(c.y + s.size_y / 2))
                    cv2.rectangle(img, p0, p1, (0, 255, 255), 2)
            tiles.append(label(img, "%s: %s" % (name, camera)))
        depth = decode(topic(frames, "front", "aligned_depth_to_color"), depth=True).astype(np.float32)
        vis = cv2.applyColorMap(np.clip(depth / 4000.0 * 255, 0, 255).astype(np.uint8), cv2.COLORMAP_TURBO)
        vis[depth == 0] = 0
        tiles.append(label(vis, "%s: front depth 0-4 m" % name))
        h = int(tiles[0].shape[0] * a.width / tiles[0].shape[1])
        rows.append(np.hstack([cv2.resize(t, (a.width, h), interpolation=cv2.INTER_AREA) for t in tiles]))
    cv2.imwrite(a.output, np.vstack(rows))
    print(a.output)


if __name__ == "__main__":
    main()
