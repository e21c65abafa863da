//! OMG CDR (XCDR1), the serialization of ROS 2 messages in rosbag2: a 4-byte
//! encapsulation header (0x00 0x01 little-endian, 0x00 0x00 big-endian), then
//! the fields in .msg order, each primitive aligned to its size counted from
//! after the header; strings as u32 length (NUL included) + bytes; sequences as
//! u32 count + elements (DDS-XTypes 1.3, §7.4.3.5 "XCDR1").
//!
//! This module holds the wire format: [`CdrReader`], [`CdrWriter`] and
//! [`decode`], which picks a message's decoder by its type name. The message
//! types are in [`messages`], each with its decoder and its encoder (the mirror
//! image, for the bags rowslam writes, [`super::writer`]): little-endian, and the message padded
//! to a multiple of 4 bytes as rmw_fastrtps (Humble's default middleware) sends
//! it; every decoder here and in rosbags / mcap-ros2-support accepts that padding.

mod messages;

pub use messages::*;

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
