//! Image payloads as image_transport writes them: JPEG colour
//! (`compressed_image_transport`) and PNG depth behind the 12-byte config header
//! of `compressed_depth_image_transport` (ROS 2 Humble, `codec.cpp`).

use jpeg_encoder::{ColorType, Encoder, SamplingFactor};

/// Why an image could not be encoded.
#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    #[error("JPEG: {0}")]
    Jpeg(#[from] jpeg_encoder::EncodingError),
    #[error("PNG: {0}")]
    Png(#[from] png::EncodingError),
    #[error("an image of {width}×{height} needs {want} samples, got {got}")]
    Size {
        width: u32,
        height: u32,
        want: usize,
        got: usize,
    },
}

/// The `format` of a colour frame: what image_transport writes for rgb8 input.
pub const JPEG_FORMAT: &str = "rgb8; jpeg compressed bgr8";
/// The `format` of a 16UC1 depth frame.
pub const DEPTH_FORMAT: &str = "16UC1; compressedDepth png";

/// RGB8 rows → baseline JPEG at `quality` (1–100), chroma subsampled 4:2:0 as
/// OpenCV's `imencode` (which `compressed_image_transport` calls) does by default;
/// it also halves the encoding time. jpeg-encoder's `simd` feature is left off:
/// its AVX2 path gives other bytes than the scalar one, so bags would depend on
/// the CPU.
pub fn jpeg(rgb: &[u8], width: u32, height: u32, quality: u8) -> Result<Vec<u8>, EncodeError> {
    check(rgb.len(), width, height, 3)?;
    let mut out = Vec::with_capacity(rgb.len() / 8);
    let (w, h) = (dimension(width)?, dimension(height)?);
    let mut encoder = Encoder::new(&mut out, quality.clamp(1, 100));
    encoder.set_sampling_factor(SamplingFactor::F_2_2);
    encoder.encode(rgb, w, h, ColorType::Rgb)?;
    Ok(out)
}

/// 16UC1 depth (mm) → compressedDepth: a ConfigHeader {format: INV_DEPTH = 0,
/// depthParam: [0, 0]} (unused for 16-bit input), then a 16-bit greyscale PNG.
pub fn compressed_depth(depth_mm: &[u16], width: u32, height: u32) -> Result<Vec<u8>, EncodeError> {
    check(depth_mm.len(), width, height, 1)?;
    let mut out = Vec::with_capacity(depth_mm.len());
    out.extend_from_slice(&0i32.to_le_bytes());
    out.extend_from_slice(&0f32.to_le_bytes());
    out.extend_from_slice(&0f32.to_le_bytes());
    // PNG stores 16-bit samples big-endian.
    let samples: Vec<u8> = depth_mm.iter().flat_map(|d| d.to_be_bytes()).collect();
    let mut encoder = png::Encoder::new(&mut out, width, height);
    encoder.set_color(png::ColorType::Grayscale);
    encoder.set_depth(png::BitDepth::Sixteen);
    encoder.set_compression(png::Compression::Fast);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(&samples)?;
    writer.finish()?;
    Ok(out)
}

fn check(len: usize, width: u32, height: u32, channels: usize) -> Result<(), EncodeError> {
    let want = width as usize * height as usize * channels;
    if len == want {
        Ok(())
    } else {
        Err(EncodeError::Size {
            width,
            height,
            want,
            got: len,
        })
    }
}

fn dimension(v: u32) -> Result<u16, EncodeError> {
    u16::try_from(v).map_err(|_| EncodeError::Size {
        width: v,
        height: v,
        want: usize::from(u16::MAX),
        got: v as usize,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_round_trips_through_the_png_behind_the_header() {
        let (w, h) = (7u32, 5u32);
        let depth: Vec<u16> = (0..w * h).map(|i| (i * 977 % 65535) as u16).collect();
        let bytes = compressed_depth(&depth, w, h).unwrap();
        assert_eq!(&bytes[..4], &[0, 0, 0, 0]);
        let decoder = png::Decoder::new(std::io::Cursor::new(&bytes[12..]));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (w, h));
        let back: Vec<u16> = buf[..info.buffer_size()]
            .chunks(2)
            .map(|c| u16::from_be_bytes([c[0], c[1]]))
            .collect();
        assert_eq!(back, depth);
    }

    #[test]
    fn jpeg_starts_with_the_soi_marker_and_rejects_a_short_buffer() {
        let rgb = vec![128u8; 16 * 8 * 3];
        let bytes = jpeg(&rgb, 16, 8, 90).unwrap();
        assert_eq!(&bytes[..2], &[0xFF, 0xD8]);
        assert!(matches!(
            jpeg(&rgb[1..], 16, 8, 90),
            Err(EncodeError::Size { .. })
        ));
    }
}
