#!/usr/bin/env python3
"""Decodes every message of a rosbag2 folder with two readers that share no code
with rowslam, and prints {"mcap": {topic: count}, "rosbags": {topic: count},
"humble_mismatches": [...]} as JSON. Exits non-zero on any failure.

(a) mcap + mcap-ros2-support: each .mcap file of the folder through
    `mcap_ros2.decoder.DecoderFactory` (parses the schema records itself).
(b) rosbags: `rosbags.rosbag2.Reader` on the folder (reads metadata.yaml), the
    types registered from the bag's own schemas with `get_types_from_msg` into
    an empty typestore, each message through `deserialize_cdr`.
Every type the bag defines that rosbags' ROS 2 Humble typestore also ships is
compared with it field for field (names, types, array sizes, constants); a
difference is listed in "humble_mismatches" and fails the run, as do readers
that disagree on the per-topic counts (rosbags, e.g., matches MCAP channels to
metadata.yaml's topics and silently skips those that differ).

Usage: read_bag.py BAG_DIR
"""
import json
import sys
from collections import Counter
from pathlib import Path


def read_with_mcap(bag: Path) -> dict:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    counts = Counter()
    files = sorted(bag.glob("*.mcap"))
    if not files:
        raise RuntimeError(f"{bag}: no .mcap file")
    for path in files:
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _schema, channel, _message, decoded in reader.iter_decoded_messages():
                if decoded is None:
                    raise RuntimeError(f"{path}: {channel.topic}: not decoded")
                counts[channel.topic] += 1
    return dict(sorted(counts.items()))


def read_with_rosbags(bag: Path) -> tuple[dict, list]:
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    typestore = get_typestore(Stores.EMPTY)
    humble = get_typestore(Stores.ROS2_HUMBLE)
    counts = Counter()
    with Reader(bag) as reader:
        types = {}
        for conn in reader.connections:
            types.update(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        typestore.register(types)
        mismatches = [
            name
            for name in sorted(types)
            if name in humble.fielddefs and humble.fielddefs[name] != typestore.fielddefs[name]
        ]
        for conn, _timestamp, raw in reader.messages():
            typestore.deserialize_cdr(raw, conn.msgtype)
            counts[conn.topic] += 1
    return dict(sorted(counts.items())), mismatches


def main() -> int:
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    bag = Path(sys.argv[1])
    mcap_counts = read_with_mcap(bag)
    rosbags_counts, mismatches = read_with_rosbags(bag)
    print(json.dumps({"mcap": mcap_counts, "rosbags": rosbags_counts,
                      "humble_mismatches": mismatches}))
    if mismatches:
        print(f"{bag}: definitions differ from ROS 2 Humble: {mismatches}", file=sys.stderr)
        return 1
    if mcap_counts != rosbags_counts:
        print(f"{bag}: the readers disagree on the messages per topic", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
