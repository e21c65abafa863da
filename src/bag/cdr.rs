//! OMG CDR (XCDR1), the serialization of ROS 2 messages in rosbag2: a 4-byte
//! encapsulation header (0x00 0x01 little-endian, 0x00 0x00 big-endian), then
//! the fields in .msg order, each primitive aligned to its size counted from
//! after the header; strings as u32 length (NUL included) + bytes; sequences as
//! u32 count + elements (DDS-XTypes 1.3, §7.4.3.5 "XCDR1").
//!
//! The decoders below are the message types a field run uses; each reads the
//! message's fields in the order of its ROS 2 Humble .msg definition.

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
}
