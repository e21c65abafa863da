#!/usr/bin/env bash
# Creates .venv with the Python tools the tests and benchmarks use: GTSAM 4.3 (the
# peer), and the tools the exports must open in (rerun-sdk of the crate's version,
# evo, geojson, pymap3d), mcap + mcap-ros2-support (an independent CDR writer
# for the bag reader's test), rosbags (a second independent reader of the bags
# rowslam writes, scripts/read_bag.py) and OpenCV (the rendered runs' feature
# check, scripts/check_render.py). Idempotent: a venv that has them costs a second.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
if ! .venv/bin/python -c "import gtsam, numpy; assert gtsam.__version__ == '4.3.0'" 2>/dev/null; then
    .venv/bin/pip install --quiet gtsam==4.3.0 numpy
fi
if ! .venv/bin/python -c "import rerun, evo, geojson, pymap3d; assert rerun.__version__ == '0.36.3'" 2>/dev/null; then
    .venv/bin/pip install --quiet rerun-sdk==0.36.3 evo==1.38.1 geojson==3.3.0 pymap3d==3.2.0
fi
if ! .venv/bin/python -c "import mcap, mcap_ros2" 2>/dev/null; then
    .venv/bin/pip install --quiet mcap==1.6.0 mcap-ros2-support==0.6.0
fi
if ! .venv/bin/python -c "import importlib.metadata as m; assert m.version('rosbags') == '0.11.9'" 2>/dev/null; then
    .venv/bin/pip install --quiet rosbags==0.11.9
fi
# The stalk detector's runtime (the library ort loads, frontend/detector/runtime.rs),
# and pycocotools, the reference the COCO scores are checked against.
if ! .venv/bin/python -c "import onnxruntime, pycocotools, onnx; assert onnxruntime.__version__ == '1.32.0'" 2>/dev/null; then
    .venv/bin/pip install --quiet onnxruntime==1.32.0 pycocotools==2.0.11 onnx==1.24.0
fi
if ! .venv/bin/python -c "import cv2; assert cv2.__version__ == '4.10.0'" 2>/dev/null; then
    .venv/bin/pip install --quiet opencv-python-headless==4.10.0.84
fi
