//! OMG CDR (XCDR1), the serialization of ROS 2 messages in rosbag2: a 4-byte
//! encapsulation header (0x00 0x01 little-endian, 0x00 0x00 big-endian), then
//! the fields in .msg order, each primitive aligned to its size counted from
//! after the header; strings as u32 length (NUL included) + bytes; sequences as
//! u32 count + elements (DDS-XTypes 1.3, §7.4.3.5 "XCDR1").
//!
//! The decoders below are the message types a field run uses; each reads the
//! message's fields in the order of its ROS 2 Humble .msg definition.
//! [`CdrWriter`] and the `encode_*` functions are their mirror images, for the
//! bags rowslam writes ([`super::writer`]): little-endian, and the message padded
//! to a multiple of 4 bytes as rmw_fastrtps (Humble's default middleware) sends
//! it; every decoder here and in rosbags / mcap-ros2-support accepts that padding.

/// Why a message could not be decoded.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum CdrError {
    #[error("the message ends at byte {at} where {needed} more bytes of {what} were expected")]
    Truncated {
        at: usize,
        needed: usize,
        what: &'static str,
    },
    #[error(
        "unknown CDR encapsulation {0:#06x} (expected 0x0001 little-endian or 0x0000 big-endian)"
    )]
    Encapsulation(u16),
    #[error("a string is not UTF-8 or lacks its terminating NUL")]
    BadString,
    #[error("{0} trailing bytes after the message")]
    Trailing(usize),
}

/// A cursor over one serialized message.
pub struct CdrReader<'a> {
    data: &'a [u8],
    pos: usize,
    little: bool,
}

impl<'a> CdrReader<'a> {
    pub fn new(data: &'a [u8]) -> Result<Self, CdrError> {
        if data.len() < 4 {
            return Err(CdrError::Truncated {
                at: 0,
                needed: 4,
                what: "the encapsulation header",
            });
        }
        let kind = u16::from_be_bytes([data[0], data[1]]);
        let little = match kind {
            0x0001 => true,
            0x0000 => false,
            other => return Err(CdrError::Encapsulation(other)),
        };
        Ok(CdrReader {
            data: &data[4..],
            pos: 0,
            little,
        })
    }

    /// `n` bytes of a primitive of size `n`, aligned to its size (at most 8).
    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], CdrError> {
        let align = n.min(8);
        if align > 1 {
            self.pos = self.pos.div_ceil(align) * align;
        }
        self.take_bytes(n, what)
    }

    fn array<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], CdrError> {
        let b = self.take(N, what)?;
        let mut out = [0u8; N];
        out.copy_from_slice(b);
        if !self.little {
            out.reverse();
        }
        Ok(out)
    }

    pub fn u8(&mut self) -> Result<u8, CdrError> {
        Ok(self.take(1, "a u8")?[0])
    }
    pub fn i8(&mut self) -> Result<i8, CdrError> {
        Ok(self.take(1, "an i8")?[0] as i8)
    }
    pub fn bool(&mut self) -> Result<bool, CdrError> {
        Ok(self.take(1, "a bool")?[0] != 0)
    }
    pub fn u16(&mut self) -> Result<u16, CdrError> {
        Ok(u16::from_le_bytes(self.array::<2>("a u16")?))
    }
    pub fn u32(&mut self) -> Result<u32, CdrError> {
        Ok(u32::from_le_bytes(self.array::<4>("a u32")?))
    }
    pub fn i32(&mut self) -> Result<i32, CdrError> {
        Ok(i32::from_le_bytes(self.array::<4>("an i32")?))
    }
    pub fn f64(&mut self) -> Result<f64, CdrError> {
        Ok(f64::from_le_bytes(self.array::<8>("an f64")?))
    }

    pub fn string(&mut self) -> Result<String, CdrError> {
        let n = self.u32()? as usize;
        if n == 0 {
            return Ok(String::new());
        }
        let bytes = self.take_bytes(n, "a string")?;
        let (last, text) = bytes.split_last().ok_or(CdrError::BadString)?;
        if *last != 0 {
            return Err(CdrError::BadString);
        }
        String::from_utf8(text.to_vec()).map_err(|_| CdrError::BadString)
    }

    /// Unaligned raw bytes (a string's or a uint8[]'s body).
    pub fn take_bytes(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], CdrError> {
        let end = self.pos + n;
        if end > self.data.len() {
            return Err(CdrError::Truncated {
                at: self.pos + 4,
                needed: end - self.data.len(),
                what,
            });
        }
        let bytes = &self.data[self.pos..end];
        self.pos = end;
        Ok(bytes)
    }

    pub fn f64s<const N: usize>(&mut self) -> Result<[f64; N], CdrError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64()?;
        }
        Ok(out)
    }

    /// Fails unless the message was read to its end (up to 3 padding bytes of
    /// the final alignment are allowed).
    pub fn finish(self) -> Result<(), CdrError> {
        match self.data.len() - self.pos {
            0..=3 => Ok(()),
            n => Err(CdrError::Trailing(n)),
        }
    }
}

/// Serializes one message: the little-endian encapsulation header 00 01 00 00,
/// then fields appended in .msg order, each primitive aligned to its size
/// counted from the end of the header (as [`CdrReader`] reads them).
#[derive(Debug)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    pub fn new() -> Self {
        CdrWriter {
            buf: vec![0x00, 0x01, 0x00, 0x00],
        }
    }

    /// Pads with zeros until the payload length is a multiple of `n`.
    fn align(&mut self, n: usize) {
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    pub fn i8(&mut self, v: i8) {
        self.buf.push(v as u8);
    }
    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }
    pub fn u16(&mut self, v: u16) {
        self.align(2);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A sequence or string length. A field run's lengths are far below 4 GiB;
    /// a longer one saturates (and the message then fails to decode) rather
    /// than panicking.
    fn len(&mut self, n: usize) {
        self.u32(u32::try_from(n).unwrap_or(u32::MAX));
    }

    /// A string: u32 length including the NUL, the bytes, the NUL.
    pub fn string(&mut self, s: &str) {
        self.len(s.len() + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// A uint8[] sequence: u32 count, then the raw bytes.
    pub fn bytes(&mut self, data: &[u8]) {
        self.len(data.len());
        self.buf.extend_from_slice(data);
    }

    /// A fixed-size float64[N] array (no count).
    pub fn f64s(&mut self, values: &[f64]) {
        for &v in values {
            self.f64(v);
        }
    }

    /// A float64[] sequence: u32 count, then the values.
    pub fn f64_seq(&mut self, values: &[f64]) {
        self.len(values.len());
        self.f64s(values);
    }

    /// The message, padded to a multiple of 4 bytes.
    pub fn finish(mut self) -> Vec<u8> {
        self.align(4);
        self.buf
    }
}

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
}

/// std_msgs/Header.
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// geometry_msgs/Pose (or Transform): position/translation and the quaternion
/// as x, y, z, w.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub position: [f64; 3],
    pub orientation: [f64; 4],
}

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

/// geometry_msgs/TransformStamped.
#[derive(Clone, Debug, PartialEq)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Pose,
}

fn time(r: &mut CdrReader) -> Result<Time, CdrError> {
    Ok(Time {
        sec: r.i32()?,
        nanosec: r.u32()?,
    })
}

fn header(r: &mut CdrReader) -> Result<Header, CdrError> {
    Ok(Header {
        stamp: time(r)?,
        frame_id: r.string()?,
    })
}

fn pose(r: &mut CdrReader) -> Result<Pose, CdrError> {
    Ok(Pose {
        position: r.f64s::<3>()?,
        orientation: r.f64s::<4>()?,
    })
}

/// std_msgs/String.
pub fn decode_string(data: &[u8]) -> Result<String, CdrError> {
    let mut r = CdrReader::new(data)?;
    let s = r.string()?;
    r.finish()?;
    Ok(s)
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

fn bytes(r: &mut CdrReader) -> Result<Vec<u8>, CdrError> {
    let n = r.u32()? as usize;
    Ok(r.take_bytes(n, "uint8[] data")?.to_vec())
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

/// A decoded message of one of the known types.
#[derive(Clone, Debug, PartialEq)]
pub enum Decoded {
    String(String),
    Odometry(Box<Odometry>),
    Tf(Vec<TransformStamped>),
    PoseWithCovariance(Box<PoseWithCovarianceStamped>),
    Imu(Box<Imu>),
    NavSatFix(Box<NavSatFix>),
    CameraInfo(Box<CameraInfo>),
    Image(Box<Image>),
    Detections(Box<(Header, Vec<Detection2D>)>),
}

/// Decodes `data` if `type_name` (ROS 2 `pkg/msg/Type`) is known; `None` if not.
pub fn decode(type_name: &str, data: &[u8]) -> Option<Result<Decoded, CdrError>> {
    Some(match type_name {
        "std_msgs/msg/String" => decode_string(data).map(Decoded::String),
        "nav_msgs/msg/Odometry" => decode_odometry(data).map(|o| Decoded::Odometry(Box::new(o))),
        "tf2_msgs/msg/TFMessage" => decode_tf(data).map(Decoded::Tf),
        "geometry_msgs/msg/PoseWithCovarianceStamped" => {
            decode_pose_with_covariance(data).map(|p| Decoded::PoseWithCovariance(Box::new(p)))
        }
        "sensor_msgs/msg/Imu" => decode_imu(data).map(|m| Decoded::Imu(Box::new(m))),
        "sensor_msgs/msg/NavSatFix" => {
            decode_nav_sat_fix(data).map(|m| Decoded::NavSatFix(Box::new(m)))
        }
        "sensor_msgs/msg/CameraInfo" => {
            decode_camera_info(data).map(|m| Decoded::CameraInfo(Box::new(m)))
        }
        "sensor_msgs/msg/Image" => decode_image(data).map(|m| Decoded::Image(Box::new(m))),
        "vision_msgs/msg/Detection2DArray" => {
            decode_detections(data).map(|d| Decoded::Detections(Box::new(d)))
        }
        "sensor_msgs/msg/CompressedImage" => {
            decode_compressed_image(data).map(|m| Decoded::Image(Box::new(m)))
        }
        _ => return None,
    })
}

fn put_header(w: &mut CdrWriter, h: &Header) {
    w.i32(h.stamp.sec);
    w.u32(h.stamp.nanosec);
    w.string(&h.frame_id);
}

fn put_pose(w: &mut CdrWriter, p: &Pose) {
    w.f64s(&p.position);
    w.f64s(&p.orientation);
}

/// std_msgs/String.
pub fn encode_string(s: &str) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.string(s);
    w.finish()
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

/// geometry_msgs/PoseWithCovarianceStamped.
pub fn encode_pose_with_covariance(p: &PoseWithCovarianceStamped) -> Vec<u8> {
    let mut w = CdrWriter::new();
    put_header(&mut w, &p.header);
    put_pose(&mut w, &p.pose);
    w.f64s(&p.covariance);
    w.finish()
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

/// sensor_msgs/CompressedImage: header, `format`, `data` (the size and
/// encoding fields of [`Image`] are not part of it and are not written).
pub fn encode_compressed_image(m: &Image) -> Vec<u8> {
    let mut w = CdrWriter::new();
    put_header(&mut w, &m.header);
    w.string(&m.format);
    w.bytes(&m.data);
    w.finish()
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

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// std_msgs/String "hi" as rosbag2 writes it: header, u32 3, "hi\0", padding.
    #[test]
    fn strings_alignment_and_truncation() {
        let data = [0, 1, 0, 0, 3, 0, 0, 0, b'h', b'i', 0, 0];
        assert_eq!(decode_string(&data).unwrap(), "hi");
        let err = decode_string(&data[..9]).unwrap_err();
        assert!(matches!(err, CdrError::Truncated { .. }), "{err}");
        assert!(matches!(
            decode_string(&[9, 9, 0, 0]),
            Err(CdrError::Encapsulation(_))
        ));
        // An f64 after a 1-byte string body is aligned to 8 from the header's end.
        let mut msg = vec![0, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0];
        msg.extend_from_slice(&2.5f64.to_le_bytes());
        let mut r = CdrReader::new(&msg).unwrap();
        assert_eq!(r.string().unwrap(), "");
        assert_eq!(r.f64().unwrap(), 2.5);
        r.finish().unwrap();
    }
    /// Odd-length strings (frame ids of 1, 2, 3, 5 bytes) put every following
    /// u32 and f64 at a different padding; each must land where the reader
    /// looks for it.
    fn header(frame: &str, sec: i32) -> Header {
        Header {
            stamp: Time {
                sec,
                nanosec: 123_456_789,
            },
            frame_id: frame.into(),
        }
    }

    fn seq(n: usize, scale: f64) -> Vec<f64> {
        (0..n).map(|i| (i as f64 + 0.5) * scale).collect()
    }

    fn arr<const N: usize>(scale: f64) -> [f64; N] {
        std::array::from_fn(|i| (i as f64 - 1.25) * scale)
    }

    fn pose(k: f64) -> Pose {
        Pose {
            position: [1.5 * k, -2.25 * k, 1e-9 * k],
            orientation: [0.1, -0.2, 0.3, 0.9273618495495704],
        }
    }

    #[test]
    fn the_writer_matches_rosbag2_bytes_and_pads_to_four() {
        // The talker bag's std_msgs/String "hi" layout (see the test above).
        assert_eq!(
            encode_string("hi"),
            [0, 1, 0, 0, 3, 0, 0, 0, b'h', b'i', 0, 0]
        );
        let mut w = CdrWriter::new();
        w.u8(7);
        w.f64(2.5);
        let bytes = w.finish();
        // 1 byte, 7 bytes of padding to the f64's 8-byte boundary, the f64.
        assert_eq!(bytes.len(), 4 + 16);
        assert_eq!(&bytes[5..12], &[0; 7]);
        let mut r = CdrReader::new(&bytes).unwrap();
        assert_eq!(r.u8().unwrap(), 7);
        assert_eq!(r.f64().unwrap(), 2.5);
        r.finish().unwrap();
    }

    #[test]
    fn every_message_type_round_trips() {
        for frame in ["", "a", "ab", "abc", "odom1", "side_color_optical"] {
            let o = Odometry {
                header: header(frame, -3),
                child_frame_id: format!("{frame}x"),
                pose: pose(2.0),
                pose_covariance: arr::<36>(0.01),
                twist: arr::<6>(0.3),
                twist_covariance: arr::<36>(-0.02),
            };
            assert_eq!(decode_odometry(&encode_odometry(&o)).unwrap(), o);

            let tf = vec![
                TransformStamped {
                    header: header(frame, 1),
                    child_frame_id: "b".into(),
                    transform: pose(1.0),
                },
                TransformStamped {
                    header: header("map", 2),
                    child_frame_id: format!("{frame}_link"),
                    transform: pose(-4.0),
                },
            ];
            assert_eq!(decode_tf(&encode_tf(&tf)).unwrap(), tf);
            assert_eq!(decode_tf(&encode_tf(&[])).unwrap(), vec![]);

            let p = PoseWithCovarianceStamped {
                header: header(frame, 9),
                pose: pose(3.0),
                covariance: arr::<36>(0.5),
            };
            assert_eq!(
                decode_pose_with_covariance(&encode_pose_with_covariance(&p)).unwrap(),
                p
            );

            let imu = Imu {
                header: header(frame, 10),
                orientation: [0.1, -0.2, 0.3, 0.9273618495495704],
                orientation_covariance: arr::<9>(0.01),
                angular_velocity: [0.01, -0.02, 0.5],
                angular_velocity_covariance: arr::<9>(1e-4),
                linear_acceleration: [0.3, 0.1, 9.81],
                linear_acceleration_covariance: arr::<9>(2e-3),
            };
            assert_eq!(decode_imu(&encode_imu(&imu)).unwrap(), imu);

            let fix = NavSatFix {
                header: header(frame, 11),
                status: -1,
                service: 0x000b,
                latitude: 40.0648123456789,
                longitude: -88.2089987654321,
                altitude: 221.25,
                position_covariance: arr::<9>(4e-4),
                position_covariance_type: 2,
            };
            assert_eq!(decode_nav_sat_fix(&encode_nav_sat_fix(&fix)).unwrap(), fix);

            for d in [seq(0, 1.0), seq(5, 0.1), seq(8, -0.01)] {
                let info = CameraInfo {
                    header: header(frame, 12),
                    height: 480,
                    width: 640,
                    distortion_model: if d.len() == 8 {
                        "rational_polynomial".into()
                    } else {
                        "plumb_bob".into()
                    },
                    d,
                    k: arr::<9>(615.0),
                    r: arr::<9>(1.0),
                    p: arr::<12>(615.0),
                    binning_x: 1,
                    binning_y: 2,
                    roi: [1, 2, 3, 4],
                    do_rectify: true,
                };
                assert_eq!(
                    decode_camera_info(&encode_camera_info(&info)).unwrap(),
                    info
                );
            }

            for n in [0usize, 1, 7, 12] {
                let image = Image {
                    header: header(frame, 14),
                    height: 2,
                    width: 3,
                    encoding: "16UC1".into(),
                    is_bigendian: n == 7,
                    step: 6,
                    format: String::new(),
                    data: (0..n as u8).collect(),
                };
                assert_eq!(decode_image(&encode_image(&image)).unwrap(), image);
                let compressed = Image {
                    header: header(frame, 13),
                    height: 0,
                    width: 0,
                    encoding: String::new(),
                    is_bigendian: false,
                    step: 0,
                    format: "16UC1; compressedDepth png".into(),
                    data: (0..n as u8).rev().collect(),
                };
                assert_eq!(
                    decode_compressed_image(&encode_compressed_image(&compressed)).unwrap(),
                    compressed
                );
            }

            let h = header(frame, 15);
            let detections = vec![
                Detection2D {
                    header: header("cam", 15),
                    results: vec![
                        Hypothesis {
                            class_id: "stalk".into(),
                            score: 0.87,
                            pose: pose(0.5),
                            covariance: arr::<36>(0.1),
                        },
                        Hypothesis {
                            class_id: "weed".into(),
                            score: 0.125,
                            pose: pose(-0.5),
                            covariance: arr::<36>(0.2),
                        },
                    ],
                    center: [312.5, 240.25, 0.05],
                    size: [14.0, 180.5],
                    id: "s305".into(),
                },
                Detection2D {
                    header: header(frame, 16),
                    results: vec![],
                    center: [100.0, 200.0, 0.1],
                    size: [9.0, 90.0],
                    id: String::new(),
                },
            ];
            let bytes = encode_detections(&h, &detections);
            assert_eq!(decode_detections(&bytes).unwrap(), (h, detections));
            assert_eq!(bytes.len() % 4, 0);
        }
    }
}
