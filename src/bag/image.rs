//! Camera frames decoded from their messages: sensor_msgs/Image (rgb8, bgr8,
//! mono8, 16UC1) and sensor_msgs/CompressedImage as image_transport writes it
//! (JPEG colour; compressedDepth: a 12-byte ConfigHeader, then a 16-bit PNG).

use super::cdr::Image;

/// Why a frame could not be decoded.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ImageError {
    #[error("JPEG: {0}")]
    Jpeg(String),
    #[error("PNG: {0}")]
    Png(String),
    #[error("encoding '{0}' is not supported")]
    Encoding(String),
    #[error("{0}")]
    Size(String),
}

/// An RGB8 frame, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct ColorFrame {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

/// A depth frame (mm, 0 = no depth), row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthFrame {
    pub width: u32,
    pub height: u32,
    pub mm: Vec<u16>,
}

/// The colour frame of an Image or a JPEG CompressedImage.
pub fn decode_color(image: &Image) -> Result<ColorFrame, ImageError> {
    if !image.format.is_empty() {
        let mut decoder = zune_jpeg::JpegDecoder::new(std::io::Cursor::new(&image.data[..]));
        let rgb = decoder
            .decode()
            .map_err(|e| ImageError::Jpeg(format!("{e:?}")))?;
        let (width, height) = decoder
            .dimensions()
            .ok_or_else(|| ImageError::Jpeg("no dimensions".into()))?;
        let (width, height) = (width as u32, height as u32);
        let pixels = width as usize * height as usize;
        return match rgb.len() {
            n if n == 3 * pixels => Ok(ColorFrame { width, height, rgb }),
            n if n == pixels => Ok(ColorFrame {
                width,
                height,
                rgb: rgb.iter().flat_map(|&g| [g, g, g]).collect(),
            }),
            n => Err(ImageError::Size(format!(
                "JPEG {width}×{height} decoded to {n} bytes"
            ))),
        };
    }
    let channels = match image.encoding.as_str() {
        "rgb8" | "bgr8" => 3,
        "mono8" => 1,
        other => return Err(ImageError::Encoding(other.to_string())),
    };
    let rows = raw_rows(image, channels)?;
    let rgb = match image.encoding.as_str() {
        "rgb8" => rows.concat(),
        "bgr8" => rows
            .iter()
            .flat_map(|r| r.chunks_exact(3).flat_map(|p| [p[2], p[1], p[0]]))
            .collect(),
        _ => rows
            .iter()
            .flat_map(|r| r.iter().flat_map(|&g| [g, g, g]))
            .collect(),
    };
    Ok(ColorFrame {
        width: image.width,
        height: image.height,
        rgb,
    })
}

/// The depth frame of a 16UC1 Image or a compressedDepth CompressedImage.
pub fn decode_depth(image: &Image) -> Result<DepthFrame, ImageError> {
    if !image.format.is_empty() {
        let png = image.data.get(12..).ok_or_else(|| {
            ImageError::Size("compressedDepth frame shorter than its header".into())
        })?;
        let mut reader = png::Decoder::new(std::io::Cursor::new(png))
            .read_info()
            .map_err(|e| ImageError::Png(e.to_string()))?;
        let size = reader
            .output_buffer_size()
            .ok_or_else(|| ImageError::Png("image too large".into()))?;
        let mut buf = vec![0; size];
        let info = reader
            .next_frame(&mut buf)
            .map_err(|e| ImageError::Png(e.to_string()))?;
        if info.bit_depth != png::BitDepth::Sixteen || info.color_type != png::ColorType::Grayscale
        {
            return Err(ImageError::Png(format!(
                "{:?} {:?}, not 16-bit grey",
                info.color_type, info.bit_depth
            )));
        }
        let mm = buf[..info.buffer_size()]
            .chunks_exact(2)
            .map(|c| u16::from_be_bytes([c[0], c[1]]))
            .collect();
        return Ok(DepthFrame {
            width: info.width,
            height: info.height,
            mm,
        });
    }
    if image.encoding != "16UC1" && image.encoding != "mono16" {
        return Err(ImageError::Encoding(image.encoding.clone()));
    }
    let rows = raw_rows(image, 2)?;
    let mm = rows
        .iter()
        .flat_map(|r| {
            r.chunks_exact(2).map(|c| {
                if image.is_bigendian {
                    u16::from_be_bytes([c[0], c[1]])
                } else {
                    u16::from_le_bytes([c[0], c[1]])
                }
            })
        })
        .collect();
    Ok(DepthFrame {
        width: image.width,
        height: image.height,
        mm,
    })
}

/// The rows of a raw Image without their padding, each `width·bytes` long.
fn raw_rows(image: &Image, bytes: usize) -> Result<Vec<&[u8]>, ImageError> {
    let (w, h, step) = (
        image.width as usize,
        image.height as usize,
        image.step as usize,
    );
    if step < w * bytes || image.data.len() < step * h {
        return Err(ImageError::Size(format!(
            "{}×{} {} with step {} needs {} bytes, the message has {}",
            w,
            h,
            image.encoding,
            step,
            step * h,
            image.data.len()
        )));
    }
    Ok((0..h)
        .map(|r| &image.data[r * step..r * step + w * bytes])
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bag::cdr::{Header, Time};

    fn raw(encoding: &str, width: u32, height: u32, step: u32, data: Vec<u8>) -> Image {
        Image {
            header: Header {
                stamp: Time { sec: 0, nanosec: 0 },
                frame_id: String::new(),
            },
            height,
            width,
            encoding: encoding.into(),
            is_bigendian: false,
            step,
            format: String::new(),
            data,
        }
    }

    #[test]
    fn raw_frames_drop_row_padding_and_reorder_bgr() {
        // 2×2 bgr8 with a 2-byte pad per row.
        let data = vec![1, 2, 3, 4, 5, 6, 0, 0, 7, 8, 9, 10, 11, 12, 0, 0];
        let c = decode_color(&raw("bgr8", 2, 2, 8, data)).unwrap();
        assert_eq!(c.rgb, vec![3, 2, 1, 6, 5, 4, 9, 8, 7, 12, 11, 10]);
        let d = decode_depth(&raw("16UC1", 2, 1, 4, vec![0x10, 0x01, 0xff, 0x00])).unwrap();
        assert_eq!(d.mm, vec![0x0110, 0x00ff]);
        assert!(matches!(
            decode_depth(&raw("16UC1", 2, 2, 4, vec![0; 6])),
            Err(ImageError::Size(_))
        ));
        assert!(matches!(
            decode_color(&raw("yuv422", 2, 2, 4, vec![0; 8])),
            Err(ImageError::Encoding(_))
        ));
    }

    #[test]
    fn encoded_frames_decode_to_what_was_encoded() {
        let (w, h) = (16u32, 8u32);
        let mm: Vec<u16> = (0..w * h).map(|i| (i * 37 % 5000) as u16).collect();
        let png = crate::sim::recording::encode::compressed_depth(&mm, w, h).unwrap();
        let mut image = raw("", 0, 0, 0, png);
        image.format = "16UC1; compressedDepth png".into();
        let d = decode_depth(&image).unwrap();
        assert_eq!((d.width, d.height, d.mm), (w, h, mm));
        let rgb: Vec<u8> = (0..w * h * 3).map(|i| (i * 11 % 256) as u8).collect();
        let jpeg = crate::sim::recording::encode::jpeg(&rgb, w, h, 95).unwrap();
        let mut image = raw("", 0, 0, 0, jpeg);
        image.format = "rgb8; jpeg compressed bgr8".into();
        let c = decode_color(&image).unwrap();
        assert_eq!((c.width, c.height, c.rgb.len()), (w, h, rgb.len()));
        let mean_error = c
            .rgb
            .iter()
            .zip(&rgb)
            .map(|(a, b)| (f64::from(*a) - f64::from(*b)).abs())
            .sum::<f64>()
            / rgb.len() as f64;
        assert!(mean_error < 40.0, "{mean_error}");
        image.data.truncate(20);
        assert!(decode_color(&image).is_err());
    }
}
