//! The stalk detector: an ONNX model run by ONNX Runtime on the side camera's
//! frames, with the pre- and post-processing in Rust.
//!
//! Two model signatures are supported, told apart by their inputs and outputs:
//! - **centre-net** (rowslam's own, `scripts/train_detector.py`): input
//!   1×3×H×W float, outputs `scores` 1×1×h×w (sigmoid, zero except at peaks)
//!   and `ltrb` 1×4×h×w; the input size, scale, mean, std and output stride
//!   are read from the model's metadata (`rowslam.*` keys);
//! - **Faster R-CNN** as torchvision exports it (the paper's detector): input
//!   3×H×W float in [0, 1] at the frame's own size (the model resizes and
//!   normalises inside), outputs `boxes` N×4, `labels` N (int64) and `scores`
//!   N; `class_id` picks the stalk class.
//!
//! - [`runtime`]: finding and loading the ONNX Runtime library.
//! - [`preprocess`]: the input tensor (area resize, normalisation).
//! - [`boxes`]: decoding, the score threshold and non-maximum suppression.
//! - [`frames`]: the detector over a camera's frames of a bag.

pub mod boxes;
pub mod frames;
pub mod preprocess;
pub mod runtime;

use std::path::{Path, PathBuf};

use ort::session::Session;
use ort::value::{Outlet, Tensor, TensorElementType};

pub use boxes::Detection;
pub use preprocess::InputFormat;

use crate::bag::image::ColorFrame;

/// The shipped model, relative to the source tree.
pub const DEFAULT_MODEL: &str = "datasets/models/stalk_detector.onnx";

/// The shipped model: under the working folder (a clone's root), else in the
/// source tree this binary was built from.
pub fn default_model() -> PathBuf {
    let here = PathBuf::from(DEFAULT_MODEL);
    if here.is_file() {
        return here;
    }
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join(DEFAULT_MODEL);
    if built.is_file() {
        built
    } else {
        here
    }
}

/// How detections are kept.
#[derive(Clone, Debug, PartialEq)]
pub struct DetectorOptions {
    /// Boxes scoring at or under this are dropped.
    pub score_threshold: f64,
    /// Overlap above which the lower-scoring of two boxes is dropped.
    pub nms_iou: f64,
    /// Boxes kept before suppression (COCO scores at most 100 per image).
    pub max_detections: usize,
    /// The stalk class of a multi-class (Faster R-CNN) model.
    pub class_id: i64,
    /// ONNX Runtime's intra-op threads.
    pub threads: usize,
}

impl Default for DetectorOptions {
    fn default() -> Self {
        DetectorOptions {
            score_threshold: 0.3,
            nms_iou: 0.5,
            max_detections: 100,
            class_id: 1,
            threads: 2,
        }
    }
}

/// Why a model could not be loaded or run.
#[derive(Debug, thiserror::Error)]
pub enum DetectorError {
    #[error("ONNX Runtime: {0}")]
    Runtime(String),
    #[error("{}: cannot load the model: {message}", path.display())]
    Model { path: PathBuf, message: String },
    #[error("{}: not a supported detector: {message}", path.display())]
    Signature { path: PathBuf, message: String },
    #[error("{}: frame {width}×{height}: {message}", path.display())]
    Frame {
        path: PathBuf,
        width: u32,
        height: u32,
        message: String,
    },
    #[error("{}: inference failed: {message}", path.display())]
    Run { path: PathBuf, message: String },
}

/// Which outputs mean what, by signature.
#[derive(Clone, Debug, PartialEq)]
enum Signature {
    CenterNet {
        input: InputFormat,
        stride: f64,
        scores: usize,
        ltrb: usize,
    },
    FasterRcnn {
        boxes: usize,
        labels: usize,
        scores: usize,
    },
}

/// A loaded model, ready for frames.
pub struct Detector {
    session: Session,
    signature: Signature,
    path: PathBuf,
    pub options: DetectorOptions,
}

impl Detector {
    /// Loads `path` and checks its signature; every failure names the file.
    pub fn load(path: &Path, options: DetectorOptions) -> Result<Detector, DetectorError> {
        let model_error = |message: String| DetectorError::Model {
            path: path.to_path_buf(),
            message,
        };
        if !path.is_file() {
            return Err(model_error("no such file".into()));
        }
        let env = runtime::environment().map_err(DetectorError::Runtime)?;
        let session = Session::builder(env)
            .and_then(|b| {
                b.with_intra_threads(options.threads.max(1))
                    .map_err(Into::into)
            })
            .and_then(|mut b| b.commit_from_file(path))
            .map_err(|e| model_error(e.to_string()))?;
        let signature = signature(&session).map_err(|message| DetectorError::Signature {
            path: path.to_path_buf(),
            message,
        })?;
        Ok(Detector {
            session,
            signature,
            path: path.to_path_buf(),
            options,
        })
    }

    /// A one-line description of the model's kind and input.
    pub fn describe(&self) -> String {
        match &self.signature {
            Signature::CenterNet { input, stride, .. } => format!(
                "centre-net, input {}×{}, stride {stride}",
                input.width, input.height
            ),
            Signature::FasterRcnn { .. } => format!(
                "Faster R-CNN (torchvision), class {}",
                self.options.class_id
            ),
        }
    }

    /// The stalks in one RGB frame, highest score first.
    pub fn detect(&mut self, frame: &ColorFrame) -> Result<Vec<Detection>, DetectorError> {
        let (w, h) = (frame.width as usize, frame.height as usize);
        if w == 0 || h == 0 || frame.rgb.len() != 3 * w * h {
            return Err(DetectorError::Frame {
                path: self.path.clone(),
                width: frame.width,
                height: frame.height,
                message: format!("{} bytes for RGB8", frame.rgb.len()),
            });
        }
        let run_error = |e: ort::Error| DetectorError::Run {
            path: self.path.clone(),
            message: e.to_string(),
        };
        let o = self.options.clone();
        let boxes = match &self.signature {
            Signature::CenterNet {
                input,
                stride,
                scores,
                ltrb,
            } => {
                let (input, stride, scores, ltrb) = (input.clone(), *stride, *scores, *ltrb);
                let data = preprocess::input_tensor(frame, &input);
                let tensor = Tensor::from_array(([1usize, 3, input.height, input.width], data))
                    .map_err(run_error)?;
                let outputs = self.session.run(ort::inputs![tensor]).map_err(run_error)?;
                let (s_shape, s) = outputs[scores]
                    .try_extract_tensor::<f32>()
                    .map_err(run_error)?;
                let (_, l) = outputs[ltrb]
                    .try_extract_tensor::<f32>()
                    .map_err(run_error)?;
                let (oh, ow) = match s_shape[..] {
                    [_, _, oh, ow] => (oh.max(0) as usize, ow.max(0) as usize),
                    _ => (0, 0),
                };
                if oh * ow == 0 || s.len() != oh * ow || l.len() != 4 * oh * ow {
                    return Err(DetectorError::Run {
                        path: self.path.clone(),
                        message: format!("outputs of {} and {} values", s.len(), l.len()),
                    });
                }
                let out = boxes::CenterNetOutput {
                    scores: s,
                    ltrb: l,
                    width: ow,
                    height: oh,
                    stride,
                };
                let scale = (
                    w as f64 / input.width as f64,
                    h as f64 / input.height as f64,
                );
                boxes::decode_center_net(
                    &out,
                    o.score_threshold as f32,
                    o.max_detections,
                    scale,
                    (w as f64, h as f64),
                )
            }
            Signature::FasterRcnn {
                boxes: b,
                labels,
                scores,
            } => {
                let (b, labels, scores) = (*b, *labels, *scores);
                let format = InputFormat {
                    width: w,
                    height: h,
                    scale: 1.0 / 255.0,
                    mean: [0.0; 3],
                    std: [1.0; 3],
                };
                let data = preprocess::input_tensor(frame, &format);
                let tensor = Tensor::from_array(([3usize, h, w], data)).map_err(run_error)?;
                let outputs = self.session.run(ort::inputs![tensor]).map_err(run_error)?;
                let (_, bx) = outputs[b].try_extract_tensor::<f32>().map_err(run_error)?;
                let (_, lb) = outputs[labels]
                    .try_extract_tensor::<i64>()
                    .map_err(run_error)?;
                let (_, sc) = outputs[scores]
                    .try_extract_tensor::<f32>()
                    .map_err(run_error)?;
                if bx.len() != 4 * sc.len() || lb.len() != sc.len() {
                    return Err(DetectorError::Run {
                        path: self.path.clone(),
                        message: format!(
                            "{} box values, {} labels and {} scores",
                            bx.len(),
                            lb.len(),
                            sc.len()
                        ),
                    });
                }
                let mut found: Vec<Detection> = (0..sc.len())
                    .filter(|&i| lb[i] == o.class_id && f64::from(sc[i]) > o.score_threshold)
                    .map(|i| Detection {
                        bbox: std::array::from_fn(|k| {
                            let limit = if k % 2 == 0 { w } else { h } as f64;
                            f64::from(bx[4 * i + k]).clamp(0.0, limit)
                        }),
                        score: f64::from(sc[i]),
                    })
                    .collect();
                found.sort_by(|a, b| b.score.total_cmp(&a.score));
                found.truncate(o.max_detections);
                found
            }
        };
        Ok(boxes::suppress(boxes, o.nms_iou))
    }
}

/// The signature of a session's model, or what is wrong with it.
fn signature(session: &Session) -> Result<Signature, String> {
    let inputs = session.inputs();
    let outputs = session.outputs();
    let listing = || {
        let f = |o: &[Outlet]| {
            o.iter()
                .map(|x| format!("{} {}", x.name(), x.dtype()))
                .collect::<Vec<_>>()
                .join(", ")
        };
        format!("inputs [{}], outputs [{}]", f(inputs), f(outputs))
    };
    let [input] = inputs else {
        return Err(format!("one image input expected; {}", listing()));
    };
    if input.dtype().tensor_type() != Some(TensorElementType::Float32) {
        return Err(format!("the input must be float32; {}", listing()));
    }
    let rank = input.dtype().tensor_shape().map_or(0, |s| s.len());
    let find = |name: &str| outputs.iter().position(|o| o.name() == name);
    let metadata = session.metadata().map_err(|e| e.to_string())?;
    match rank {
        4 => {
            let format = metadata.custom("rowslam.format");
            if format.as_deref() != Some("centernet-ltrb") {
                return Err(format!(
                    "a 1×3×H×W input needs metadata rowslam.format = centernet-ltrb (has {format:?}); {}",
                    listing()
                ));
            }
            let (Some(scores), Some(ltrb)) = (find("scores"), find("ltrb")) else {
                return Err(format!(
                    "outputs `scores` and `ltrb` expected; {}",
                    listing()
                ));
            };
            let number = |key: &str| -> Result<f64, String> {
                let v = metadata
                    .custom(&format!("rowslam.{key}"))
                    .ok_or_else(|| format!("metadata rowslam.{key} is missing"))?;
                v.trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite() && *x > 0.0)
                    .ok_or_else(|| {
                        format!("metadata rowslam.{key} = {v:?} is not a positive number")
                    })
            };
            let triple = |key: &str| -> Result<[f32; 3], String> {
                let v = metadata
                    .custom(&format!("rowslam.{key}"))
                    .ok_or_else(|| format!("metadata rowslam.{key} is missing"))?;
                let xs: Vec<f32> = v
                    .split(',')
                    .filter_map(|x| x.trim().parse::<f32>().ok())
                    .filter(|x| x.is_finite())
                    .collect();
                <[f32; 3]>::try_from(xs)
                    .map_err(|_| format!("metadata rowslam.{key} = {v:?} is not three numbers"))
            };
            let (width, height) = (number("input_width")?, number("input_height")?);
            if width > 8192.0 || height > 8192.0 || width.fract() != 0.0 || height.fract() != 0.0 {
                return Err(format!("input size {width}×{height} in the metadata"));
            }
            let std = triple("std")?;
            if std.iter().any(|s| *s <= 0.0) {
                return Err(format!("metadata rowslam.std {std:?} must be positive"));
            }
            let input = InputFormat {
                width: width as usize,
                height: height as usize,
                scale: number("scale")? as f32,
                mean: triple("mean")?,
                std,
            };
            if let Some(shape) = input_shape(inputs) {
                let expect = [1, 3, input.height as i64, input.width as i64];
                if shape.iter().zip(expect).any(|(&d, e)| d >= 0 && d != e) {
                    return Err(format!(
                        "input shape {shape:?} is not 1×3×{}×{} as the metadata says",
                        input.height, input.width
                    ));
                }
            }
            Ok(Signature::CenterNet {
                input,
                stride: number("stride")?,
                scores,
                ltrb,
            })
        }
        3 => {
            let (Some(boxes), Some(labels), Some(scores)) =
                (find("boxes"), find("labels"), find("scores"))
            else {
                return Err(format!(
                    "a 3×H×W input needs outputs `boxes`, `labels` and `scores` (torchvision's Faster R-CNN); {}",
                    listing()
                ));
            };
            if outputs[labels].dtype().tensor_type() != Some(TensorElementType::Int64) {
                return Err(format!("`labels` must be int64; {}", listing()));
            }
            Ok(Signature::FasterRcnn {
                boxes,
                labels,
                scores,
            })
        }
        _ => Err(format!(
            "the input must be 1×3×H×W (centre-net) or 3×H×W (Faster R-CNN); {}",
            listing()
        )),
    }
}

fn input_shape(inputs: &[Outlet]) -> Option<Vec<i64>> {
    inputs.first()?.dtype().tensor_shape().map(|s| s.to_vec())
}
