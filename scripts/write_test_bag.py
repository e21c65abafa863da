#!/usr/bin/env python3
"""Writes an MCAP bag with one message of each sensor type a field run carries, using
the Python `mcap-ros2-support` writer (an implementation independent of rowslam's),
and prints the values it wrote as JSON, for tests/bags.rs to compare its decoding with.
Usage: write_test_bag.py OUT.mcap
"""
import json, sys
from mcap_ros2.writer import Writer

SEP = "\n" + "=" * 80 + "\n"
TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec"
HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id"
QUAT = "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w"
VEC3 = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z"

SCHEMAS = {
    "sensor_msgs/msg/Imu": SEP.join([
        "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n"
        "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n"
        "geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance",
        HEADER, TIME, QUAT, VEC3]),
    "sensor_msgs/msg/NavSatFix": SEP.join([
        "std_msgs/Header header\nsensor_msgs/NavSatStatus status\nfloat64 latitude\nfloat64 longitude\n"
        "float64 altitude\nfloat64[9] position_covariance\nuint8 position_covariance_type",
        HEADER, TIME, "MSG: sensor_msgs/NavSatStatus\nint8 status\nuint16 service"]),
    "sensor_msgs/msg/CameraInfo": SEP.join([
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\n"
        "float64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\n"
        "sensor_msgs/RegionOfInterest roi",
        HEADER, TIME,
        "MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify"]),
    "sensor_msgs/msg/CompressedImage": SEP.join([
        "std_msgs/Header header\nstring format\nuint8[] data", HEADER, TIME]),
    "vision_msgs/msg/Detection2DArray": SEP.join([
        "std_msgs/Header header\nvision_msgs/Detection2D[] detections", HEADER, TIME,
        "MSG: vision_msgs/Detection2D\nstd_msgs/Header header\nvision_msgs/ObjectHypothesisWithPose[] results\n"
        "vision_msgs/BoundingBox2D bbox\nstring id",
        "MSG: vision_msgs/ObjectHypothesisWithPose\nvision_msgs/ObjectHypothesis hypothesis\n"
        "geometry_msgs/PoseWithCovariance pose",
        "MSG: vision_msgs/ObjectHypothesis\nstring class_id\nfloat64 score",
        "MSG: geometry_msgs/PoseWithCovariance\ngeometry_msgs/Pose pose\nfloat64[36] covariance",
        "MSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation",
        "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z", QUAT,
        "MSG: vision_msgs/BoundingBox2D\nvision_msgs/Pose2D center\nfloat64 size_x\nfloat64 size_y",
        "MSG: vision_msgs/Pose2D\nvision_msgs/Point2D position\nfloat64 theta",
        "MSG: vision_msgs/Point2D\nfloat64 x\nfloat64 y"]),
    "sensor_msgs/msg/Image": SEP.join([
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\n"
        "uint32 step\nuint8[] data", HEADER, TIME]),
}


def header(sec, frame):
    return {"stamp": {"sec": sec, "nanosec": 250000000}, "frame_id": frame}


def main():
    out = sys.argv[1]
    msgs = {
        "/back/imu": ("sensor_msgs/msg/Imu", {
            "header": header(10, "back_imu"), "orientation": {"x": 0.1, "y": -0.2, "z": 0.3, "w": 0.9273618495495704},
            "orientation_covariance": [0.01 * i for i in range(9)],
            "angular_velocity": {"x": 0.01, "y": -0.02, "z": 0.5}, "angular_velocity_covariance": [1e-4] * 9,
            "linear_acceleration": {"x": 0.3, "y": 0.1, "z": 9.81}, "linear_acceleration_covariance": [2e-3] * 9}),
        "/gnss/fix": ("sensor_msgs/msg/NavSatFix", {
            "header": header(11, "gnss"), "status": {"status": 2, "service": 1},
            "latitude": 40.0648123456789, "longitude": -88.2089987654321, "altitude": 221.25,
            "position_covariance": [0.0004, 0, 0, 0, 0.0004, 0, 0, 0, 0.0016], "position_covariance_type": 2}),
        "/side/color/camera_info": ("sensor_msgs/msg/CameraInfo", {
            "header": header(12, "side_color_optical"), "height": 480, "width": 640, "distortion_model": "plumb_bob",
            "d": [0.1, -0.2, 0.001, 0.002, 0.0], "k": [615.0, 0, 320.0, 0, 615.0, 240.0, 0, 0, 1],
            "r": [1, 0, 0, 0, 1, 0, 0, 0, 1], "p": [615.0, 0, 320.0, 0, 0, 615.0, 240.0, 0, 0, 0, 1, 0],
            "binning_x": 0, "binning_y": 0,
            "roi": {"x_offset": 1, "y_offset": 2, "height": 3, "width": 4, "do_rectify": True}}),
        "/side/color/image_raw/compressed": ("sensor_msgs/msg/CompressedImage", {
            "header": header(13, "side_color_optical"), "format": "jpeg", "data": list(range(7))}),
        "/side/detections": ("vision_msgs/msg/Detection2DArray", {
            "header": header(15, "side_color_optical"),
            "detections": [
                {"header": header(15, "side_color_optical"),
                 "results": [{"hypothesis": {"class_id": "stalk", "score": 0.87},
                              "pose": {"pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0},
                                                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                                       "covariance": [0.0] * 36}}],
                 "bbox": {"center": {"position": {"x": 312.5, "y": 240.25}, "theta": 0.0}, "size_x": 14.0, "size_y": 180.5},
                 "id": "track-17"},
                {"header": header(15, "side_color_optical"), "results": [],
                 "bbox": {"center": {"position": {"x": 100.0, "y": 200.0}, "theta": 0.1}, "size_x": 9.0, "size_y": 90.0},
                 "id": ""}]}),
        "/side/aligned_depth_to_color/image_raw": ("sensor_msgs/msg/Image", {
            "header": header(14, "side_color_optical"), "height": 2, "width": 3, "encoding": "16UC1",
            "is_bigendian": 0, "step": 6, "data": list(range(12))}),
    }
    with open(out, "wb") as f:
        writer = Writer(f)
        schemas = {name: writer.register_msgdef(name, text) for name, text in SCHEMAS.items()}
        for i, (topic, (type_name, msg)) in enumerate(msgs.items()):
            writer.write_message(topic=topic, schema=schemas[type_name], message=msg, log_time=1000 + i, publish_time=1000 + i)
        writer.finish()
    print(json.dumps({topic: {"type": t, "msg": m} for topic, (t, m) in msgs.items()}))


if __name__ == "__main__":
    main()
