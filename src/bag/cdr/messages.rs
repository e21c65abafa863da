//! The message types a field run uses, each as its struct, its decoder and its
//! encoder side by side, in the field order of its ROS 2 Humble .msg definition.

use super::{CdrError, CdrReader, CdrWriter};

// ---- builtin_interfaces/Time, std_msgs/Header, geometry_msgs/Pose: the parts other messages share ----

/// builtin_interfaces/Time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    pub fn seconds(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }

    /// Nanoseconds since the epoch; a stamp before it counts as 0.
    pub fn nanoseconds(&self) -> u64 {
        (i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)).max(0) as u64
    }
}

pub(super) fn time(r: &mut CdrReader) -> Result<Time, CdrError> {
    Ok(Time {
        sec: r.i32()?,
        nanosec: r.u32()?,
    })
}

/// std_msgs/Header.
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

pub(super) fn header(r: &mut CdrReader) -> Result<Header, CdrError> {
    Ok(Header {
        stamp: time(r)?,
        frame_id: r.string()?,
    })
}

/// The std_msgs/Header that every stamped message starts with, read without the
/// rest of the message (a camera frame's stamp without copying its pixels).
pub fn decode_header(data: &[u8]) -> Result<Header, CdrError> {
    header(&mut CdrReader::new(data)?)
}

pub(super) fn put_header(w: &mut CdrWriter, h: &Header) {
    w.i32(h.stamp.sec);
    w.u32(h.stamp.nanosec);
    w.string(&h.frame_id);
}

/// geometry_msgs/Pose (or Transform): position/translation and the quaternion
/// as x, y, z, w.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub position: [f64; 3],
    pub orientation: [f64; 4],
}

pub(super) fn pose(r: &mut CdrReader) -> Result<Pose, CdrError> {
    Ok(Pose {
        position: r.f64s::<3>()?,
        orientation: r.f64s::<4>()?,
    })
}

pub(super) fn put_pose(w: &mut CdrWriter, p: &Pose) {
    w.f64s(&p.position);
    w.f64s(&p.orientation);
}

// ---- std_msgs/String ----

/// std_msgs/String.
pub fn decode_string(data: &[u8]) -> Result<String, CdrError> {
    let mut r = CdrReader::new(data)?;
    let s = r.string()?;
    r.finish()?;
    Ok(s)
}

/// std_msgs/String.
pub fn encode_string(s: &str) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.string(s);
    w.finish()
}

// ---- nav_msgs/Odometry ----

/// nav_msgs/Odometry.
#[derive(Clone, Debug, PartialEq)]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: Pose,
    /// Row-major 6×6 over (x, y, z, rot x, rot y, rot z).
    pub pose_covariance: [f64; 36],
    /// Linear then angular.
    pub twist: [f64; 6],
    pub twist_covariance: [f64; 36],
}

/// nav_msgs/Odometry: header, child_frame_id, PoseWithCovariance, TwistWithCovariance.
pub fn decode_odometry(data: &[u8]) -> Result<Odometry, CdrError> {
    let mut r = CdrReader::new(data)?;
    let header = header(&mut r)?;
    let child_frame_id = r.string()?;
    let pose = pose(&mut r)?;
    let pose_covariance = r.f64s::<36>()?;
    let twist = r.f64s::<6>()?;
    let twist_covariance = r.f64s::<36>()?;
    r.finish()?;
    Ok(Odometry {
        header,
        child_frame_id,
        pose,
        pose_covariance,
        twist,
        twist_covariance,
    })
}

/// nav_msgs/Odometry.
pub fn encode_odometry(o: &Odometry) -> Vec<u8> {
    let mut w = CdrWriter::new();
    put_header(&mut w, &o.header);
    w.string(&o.child_frame_id);
    put_pose(&mut w, &o.pose);
    w.f64s(&o.pose_covariance);
    w.f64s(&o.twist);
    w.f64s(&o.twist_covariance);
    w.finish()
}

// ---- tf2_msgs/TFMessage ----

/// geometry_msgs/TransformStamped.
#[derive(Clone, Debug, PartialEq)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Pose,
}

/// tf2_msgs/TFMessage: a sequence of TransformStamped.
pub fn decode_tf(data: &[u8]) -> Result<Vec<TransformStamped>, CdrError> {
    let mut r = CdrReader::new(data)?;
    let n = r.u32()? as usize;
    let mut out = Vec::with_capacity(n.min(1024));
    for _ in 0..n {
        let header = header(&mut r)?;
        let child_frame_id = r.string()?;
        let transform = pose(&mut r)?;
        out.push(TransformStamped {
            header,
            child_frame_id,
            transform,
        });
    }
    r.finish()?;
    Ok(out)
}

/// tf2_msgs/TFMessage.
pub fn encode_tf(transforms: &[TransformStamped]) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.len(transforms.len());
    for t in transforms {
        put_header(&mut w, &t.header);
        w.string(&t.child_frame_id);
        put_pose(&mut w, &t.transform);
    }
    w.finish()
}

// ---- geometry_msgs/PoseWithCovarianceStamped ----

/// geometry_msgs/PoseWithCovarianceStamped (e.g. AMCL's estimate).
#[derive(Clone, Debug, PartialEq)]
pub struct PoseWithCovarianceStamped {
    pub header: Header,
    pub pose: Pose,
    pub covariance: [f64; 36],
}

pub fn decode_pose_with_covariance(data: &[u8]) -> Result<PoseWithCovarianceStamped, CdrError> {
    let mut r = CdrReader::new(data)?;
    let header = header(&mut r)?;
    let pose = pose(&mut r)?;
    let covariance = r.f64s::<36>()?;
    r.finish()?;
    Ok(PoseWithCovarianceStamped {
        header,
        pose,
        covariance,
    })
}

/// geometry_msgs/PoseWithCovarianceStamped.
pub fn encode_pose_with_covariance(p: &PoseWithCovarianceStamped) -> Vec<u8> {
    let mut w = CdrWriter::new();
    put_header(&mut w, &p.header);
    put_pose(&mut w, &p.pose);
    w.f64s(&p.covariance);
    w.finish()
}

// ---- sensor_msgs/Imu ----

/// sensor_msgs/Imu.
#[derive(Clone, Debug, PartialEq)]
pub struct Imu {
    pub header: Header,
    /// x, y, z, w.
    pub orientation: [f64; 4],
    pub orientation_covariance: [f64; 9],
    pub angular_velocity: [f64; 3],
    pub angular_velocity_covariance: [f64; 9],
    pub linear_acceleration: [f64; 3],
    pub linear_acceleration_covariance: [f64; 9],
}

pub fn decode_imu(data: &[u8]) -> Result<Imu, CdrError> {
    let mut r = CdrReader::new(data)?;
    let imu = Imu {
        header: header(&mut r)?,
        orientation: r.f64s::<4>()?,
        orientation_covariance: r.f64s::<9>()?,
        angular_velocity: r.f64s::<3>()?,
        angular_velocity_covariance: r.f64s::<9>()?,
        linear_acceleration: r.f64s::<3>()?,
        linear_acceleration_covariance: r.f64s::<9>()?,
    };
    r.finish()?;
    Ok(imu)
}

/// sensor_msgs/Imu.
pub fn encode_imu(m: &Imu) -> Vec<u8> {
    let mut w = CdrWriter::new();
    put_header(&mut w, &m.header);
    w.f64s(&m.orientation);
    w.f64s(&m.orientation_covariance);
    w.f64s(&m.angular_velocity);
    w.f64s(&m.angular_velocity_covariance);
    w.f64s(&m.linear_acceleration);
    w.f64s(&m.linear_acceleration_covariance);
    w.finish()
}

// ---- sensor_msgs/NavSatFix ----

/// sensor_msgs/NavSatFix.
#[derive(Clone, Debug, PartialEq)]
pub struct NavSatFix {
    pub header: Header,
    /// NavSatStatus: status (−1 no fix … 2 GBAS fix) and service bits.
    pub status: i8,
    pub service: u16,
    pub latitude: f64,
    pub longitude: f64,
    pub altitude: f64,
    pub position_covariance: [f64; 9],
    pub position_covariance_type: u8,
}

pub fn decode_nav_sat_fix(data: &[u8]) -> Result<NavSatFix, CdrError> {
    let mut r = CdrReader::new(data)?;
    let fix = NavSatFix {
        header: header(&mut r)?,
        status: r.i8()?,
        service: r.u16()?,
        latitude: r.f64()?,
        longitude: r.f64()?,
        altitude: r.f64()?,
        position_covariance: r.f64s::<9>()?,
        position_covariance_type: r.u8()?,
    };
    r.finish()?;
    Ok(fix)
}

/// sensor_msgs/NavSatFix (its NavSatStatus inline: int8 status, uint16 service).
pub fn encode_nav_sat_fix(m: &NavSatFix) -> Vec<u8> {
    let mut w = CdrWriter::new();
    put_header(&mut w, &m.header);
    w.i8(m.status);
    w.u16(m.service);
    w.f64(m.latitude);
    w.f64(m.longitude);
    w.f64(m.altitude);
    w.f64s(&m.position_covariance);
    w.u8(m.position_covariance_type);
    w.finish()
}

// ---- sensor_msgs/CameraInfo ----

/// sensor_msgs/CameraInfo.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraInfo {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub distortion_model: String,
    pub d: Vec<f64>,
    pub k: [f64; 9],
    pub r: [f64; 9],
    pub p: [f64; 12],
    pub binning_x: u32,
    pub binning_y: u32,
    /// x_offset, y_offset, height, width.
    pub roi: [u32; 4],
    pub do_rectify: bool,
}

pub fn decode_camera_info(data: &[u8]) -> Result<CameraInfo, CdrError> {
    let mut r = CdrReader::new(data)?;
    let header = header(&mut r)?;
    let (height, width) = (r.u32()?, r.u32()?);
    let distortion_model = r.string()?;
    let n = r.u32()? as usize;
    let mut d = Vec::with_capacity(n.min(64));
    for _ in 0..n {
        d.push(r.f64()?);
    }
    let info = CameraInfo {
        header,
        height,
        width,
        distortion_model,
        d,
        k: r.f64s::<9>()?,
        r: r.f64s::<9>()?,
        p: r.f64s::<12>()?,
        binning_x: r.u32()?,
        binning_y: r.u32()?,
        roi: [r.u32()?, r.u32()?, r.u32()?, r.u32()?],
        do_rectify: r.bool()?,
    };
    r.finish()?;
    Ok(info)
}

/// sensor_msgs/CameraInfo (its RegionOfInterest inline).
pub fn encode_camera_info(m: &CameraInfo) -> Vec<u8> {
    let mut w = CdrWriter::new();
    put_header(&mut w, &m.header);
    w.u32(m.height);
    w.u32(m.width);
    w.string(&m.distortion_model);
    w.f64_seq(&m.d);
    w.f64s(&m.k);
    w.f64s(&m.r);
    w.f64s(&m.p);
    w.u32(m.binning_x);
    w.u32(m.binning_y);
    for v in m.roi {
        w.u32(v);
    }
    w.bool(m.do_rectify);
    w.finish()
}

// ---- sensor_msgs/Image and CompressedImage ----

/// sensor_msgs/Image, or sensor_msgs/CompressedImage (then `format` is set and
/// the size fields are 0).
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub encoding: String,
    pub is_bigendian: bool,
    pub step: u32,
    pub format: String,
    pub data: Vec<u8>,
}

pub(super) fn bytes(r: &mut CdrReader) -> Result<Vec<u8>, CdrError> {
    let n = r.u32()? as usize;
    Ok(r.take_bytes(n, "uint8[] data")?.to_vec())
}

pub fn decode_image(data: &[u8]) -> Result<Image, CdrError> {
    let mut r = CdrReader::new(data)?;
    let image = Image {
        header: header(&mut r)?,
        height: r.u32()?,
        width: r.u32()?,
        encoding: r.string()?,
        is_bigendian: r.u8()? != 0,
        step: r.u32()?,
        format: String::new(),
        data: bytes(&mut r)?,
    };
    r.finish()?;
    Ok(image)
}

/// sensor_msgs/Image (`format` is not part of it and is not written).
pub fn encode_image(m: &Image) -> Vec<u8> {
    let mut w = CdrWriter::new();
    put_header(&mut w, &m.header);
    w.u32(m.height);
    w.u32(m.width);
    w.string(&m.encoding);
    w.u8(u8::from(m.is_bigendian));
    w.u32(m.step);
    w.bytes(&m.data);
    w.finish()
}

pub fn decode_compressed_image(data: &[u8]) -> Result<Image, CdrError> {
    let mut r = CdrReader::new(data)?;
    let image = Image {
        header: header(&mut r)?,
        height: 0,
        width: 0,
        encoding: String::new(),
        is_bigendian: false,
        step: 0,
        format: r.string()?,
        data: bytes(&mut r)?,
    };
    r.finish()?;
    Ok(image)
}

/// sensor_msgs/CompressedImage: header, `format`, `data` (the size and
/// encoding fields of [`Image`] are not part of it and are not written).
pub fn encode_compressed_image(m: &Image) -> Vec<u8> {
    let mut w = CdrWriter::new();
    put_header(&mut w, &m.header);
    w.string(&m.format);
    w.bytes(&m.data);
    w.finish()
}

// ---- vision_msgs/Detection2DArray ----

/// vision_msgs/ObjectHypothesisWithPose (vision_msgs 4.x, ROS 2 Humble).
#[derive(Clone, Debug, PartialEq)]
pub struct Hypothesis {
    pub class_id: String,
    pub score: f64,
    pub pose: Pose,
    pub covariance: [f64; 36],
}

/// vision_msgs/Detection2D: hypotheses, the box (centre x, y, θ and size, px)
/// and the tracking id.
#[derive(Clone, Debug, PartialEq)]
pub struct Detection2D {
    pub header: Header,
    pub results: Vec<Hypothesis>,
    pub center: [f64; 3],
    pub size: [f64; 2],
    pub id: String,
}

/// vision_msgs/Detection2DArray.
pub fn decode_detections(data: &[u8]) -> Result<(Header, Vec<Detection2D>), CdrError> {
    let mut r = CdrReader::new(data)?;
    let h = header(&mut r)?;
    let n = r.u32()? as usize;
    let mut detections = Vec::with_capacity(n.min(4096));
    for _ in 0..n {
        let dh = header(&mut r)?;
        let m = r.u32()? as usize;
        let mut results = Vec::with_capacity(m.min(64));
        for _ in 0..m {
            results.push(Hypothesis {
                class_id: r.string()?,
                score: r.f64()?,
                pose: pose(&mut r)?,
                covariance: r.f64s::<36>()?,
            });
        }
        detections.push(Detection2D {
            header: dh,
            results,
            center: r.f64s::<3>()?,
            size: r.f64s::<2>()?,
            id: r.string()?,
        });
    }
    r.finish()?;
    Ok((h, detections))
}

/// vision_msgs/Detection2DArray (vision_msgs 4.x, Humble).
pub fn encode_detections(header: &Header, detections: &[Detection2D]) -> Vec<u8> {
    let mut w = CdrWriter::new();
    put_header(&mut w, header);
    w.len(detections.len());
    for d in detections {
        put_header(&mut w, &d.header);
        w.len(d.results.len());
        for r in &d.results {
            w.string(&r.class_id);
            w.f64(r.score);
            put_pose(&mut w, &r.pose);
            w.f64s(&r.covariance);
        }
        w.f64s(&d.center);
        w.f64s(&d.size);
        w.string(&d.id);
    }
    w.finish()
}
