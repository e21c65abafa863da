//! The rowslam graph file (`graph.json`): the seam between frontend and backend.
//!
//! A versioned JSON document holding the cameras, every variable with its initial
//! value, and every factor as a typed record: its kind, its keys (as printed,
//! `x12`), its measurement, its noise (1-σ per residual component, in the units of
//! the factor's residual) and its robust kernel. Stalk detections keep their frame,
//! camera and box, so metrics such as the re-projection error can be computed from
//! the file alone. Records are plain data: ablations filter them, the paper's
//! initializer reads them, and [`GraphFile::to_graph`] turns them into factors
//! ([`super::record_factor`] knows which factor each record becomes).
//!
//! Version history: 1 — first release.

use std::collections::BTreeSet;
use std::path::Path;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::record_factor;
use super::versioned::{parse_versioned, read_versioned, VersionedError};
use super::PoseRecord;
use crate::geo::GeoOrigin;
use crate::graph::{
    Camera, FactorGraph, FactorKind, Key, NoiseModel, Plane3, RobustKernel, Unit3, Value, Values,
};

pub const GRAPH_FORMAT: &str = "rowslam-graph";
pub const GRAPH_VERSION: u32 = 1;

/// Why a graph file could not be read or used. Messages name the file and the record.
#[derive(Debug, thiserror::Error)]
pub enum GraphFileError {
    #[error("{path}: cannot read: {error}")]
    Io { path: String, error: std::io::Error },
    #[error("{path}: not a rowslam graph file: {message}")]
    Parse { path: String, message: String },
    #[error("{path}: format is '{found}', expected '{GRAPH_FORMAT}'")]
    Format { path: String, found: String },
    #[error("{path}: graph file version {found} is newer than this rowslam reads (up to {GRAPH_VERSION}); upgrade rowslam")]
    NewerVersion { path: String, found: u32 },
    #[error("{path}: {what}")]
    Invalid { path: String, what: String },
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GraphFile {
    pub format: String,
    pub version: u32,
    /// Cameras referenced by index from the records.
    pub cameras: Vec<Camera>,
    /// Nominal distance between neighbouring rows (m), if the field has one.
    pub row_spacing_m: Option<f64>,
    pub variables: Vec<VariableRecord>,
    pub factors: Vec<FactorRecord>,
    /// Time of each keyframe (s; keyframe i is x{i}), for trajectories out.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub keyframe_stamps: Vec<f64>,
    /// Where the world frame (local ENU) sits on the globe, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub origin: Option<GeoOrigin>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VariableRecord {
    pub key: String,
    #[serde(flatten)]
    pub value: ValueRecord,
}

/// A variable's value as written in files.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type")]
pub enum ValueRecord {
    SE3 {
        pose: PoseRecord,
    },
    Point3 {
        point: [f64; 3],
    },
    /// n·(x − anchor) + anchor_distance = 0.
    Plane3 {
        normal: [f64; 3],
        anchor: [f64; 3],
        anchor_distance: f64,
    },
    Scalar {
        value: f64,
    },
}

impl ValueRecord {
    pub fn from_value(value: &Value) -> Option<Self> {
        Some(match value {
            Value::SE3(x) => ValueRecord::SE3 { pose: x.into() },
            Value::Point3(p) => ValueRecord::Point3 {
                point: [p.x, p.y, p.z],
            },
            Value::Plane3(p) => ValueRecord::Plane3 {
                normal: (*p.normal().vector()).into(),
                anchor: (*p.anchor()).into(),
                anchor_distance: p.anchor_distance(),
            },
            Value::Scalar(v) => ValueRecord::Scalar { value: *v },
            Value::SE2(_) | Value::Unit3(_) | Value::SnavelyCamera(_) => return None,
        })
    }

    pub fn to_value(&self) -> Option<Value> {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        Some(match self {
            ValueRecord::SE3 { pose } => Value::SE3(pose.to_se3()?),
            ValueRecord::Point3 { point } if finite(point) => Value::Point3(Vector3::from(*point)),
            ValueRecord::Plane3 {
                normal,
                anchor,
                anchor_distance,
            } if finite(anchor) && anchor_distance.is_finite() => {
                let n = Unit3::new(Vector3::from(*normal))?;
                Value::Plane3(Plane3::from_anchor(
                    n,
                    Vector3::from(*anchor),
                    *anchor_distance,
                ))
            }
            ValueRecord::Scalar { value } if value.is_finite() => Value::Scalar(*value),
            _ => return None,
        })
    }
}

impl From<VersionedError> for GraphFileError {
    fn from(e: VersionedError) -> Self {
        match e {
            VersionedError::Io { path, error } => GraphFileError::Io { path, error },
            VersionedError::Parse { path, message, .. } => GraphFileError::Parse { path, message },
            VersionedError::Format { path, found, .. } => GraphFileError::Format { path, found },
            VersionedError::NewerVersion { path, found, .. } => {
                GraphFileError::NewerVersion { path, found }
            }
        }
    }
}

/// One factor as written in files.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FactorRecord {
    /// The kind name (`stalk_detection`, ...), as `FactorKind::name`.
    pub kind: String,
    pub keys: Vec<String>,
    pub measurement: Measurement,
    /// 1-σ of each residual component (residual units).
    pub sigmas: Vec<f64>,
    /// `huber:1.345`, `cauchy:2`, ...; absent for none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kernel: Option<String>,
}

impl FactorRecord {
    /// The keys with a refined camera extrinsic (`e`, second key of a camera
    /// factor) left out: what the measurement's doc line lists.
    pub fn model_keys(&self) -> Vec<Key> {
        let mut keys: Vec<Key> = self.keys.iter().filter_map(|k| Key::parse(k)).collect();
        if keys.len() > 2 && keys[1].letter() == 'e' {
            keys.remove(1);
        }
        keys
    }
}

/// The measurement of a factor record; which keys it takes is in each doc line
/// (camera factors may carry the camera's `e` key second).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Measurement {
    /// \[x_from, x_to\] or \[x_from, x_to, k\]: X_from⁻¹·X_to, its translation
    /// scaled by (1 + k) when the odometry's scale error is a variable.
    Between { relative: PoseRecord },
    /// \[k\]: a prior on a scalar variable.
    ScalarPrior { value: f64 },
    /// \[x\]: the pose.
    PosePrior { pose: PoseRecord },
    /// \[x, g\]: the plane in camera coordinates.
    GroundPlane {
        camera: usize,
        normal: [f64; 3],
        d: f64,
    },
    /// \[x, p\]: the row direction in camera coordinates.
    CornLine { camera: usize, direction: [f64; 3] },
    /// \[x, s, g\]: the box of detection `detection` (id) at keyframe `frame`;
    /// the factor measures its centre, or (u = `centre_u`, v of the centre) where
    /// the builder placed the axis of a box cut by the image border.
    StalkDetection {
        camera: usize,
        frame: usize,
        detection: usize,
        track: u64,
        bbox: [f64; 4],
        #[serde(default, skip_serializing_if = "Option::is_none")]
        centre_u: Option<f64>,
    },
    /// \[s, plane\]: the point lies on the plane.
    PointOnPlane,
    /// \[p, g\]: the planes are perpendicular.
    Perpendicular,
    /// \[a, b\]: same normal, (a − b) distance at `reference` = `offset`.
    ParallelPlanes { reference: [f64; 3], offset: f64 },
    /// \[x, p\]: the plane's distance from camera `camera` at x, from SfM with frame `partner`.
    PlaneDistance {
        camera: usize,
        distance: f64,
        partner: usize,
    },
    /// \[x\]: antenna at `lever_arm` (body) is at `position` (ENU).
    Gnss {
        lever_arm: [f64; 3],
        position: [f64; 3],
    },
    /// \[x\]: the IMU's up direction (against gravity) in the body frame.
    Gravity { up: [f64; 3] },
}

/// Which records to use and how: the ablation and kernel switches.
#[derive(Clone, Debug, Default)]
pub struct GraphSelection {
    pub disabled: BTreeSet<FactorKind>,
    /// Kernel overrides per kind; `None` in the map removes the kernel.
    pub kernels: Vec<(FactorKind, Option<RobustKernel>)>,
}

impl GraphFile {
    pub fn new(cameras: Vec<Camera>, row_spacing_m: Option<f64>) -> Self {
        GraphFile {
            format: GRAPH_FORMAT.to_string(),
            version: GRAPH_VERSION,
            cameras,
            row_spacing_m,
            variables: Vec::new(),
            factors: Vec::new(),
            keyframe_stamps: Vec::new(),
            origin: None,
        }
    }

    /// Reads and checks a graph file: format, version, keys, cameras, numbers.
    pub fn read(path: &Path) -> Result<Self, GraphFileError> {
        let file: GraphFile = read_versioned(path, GRAPH_FORMAT, GRAPH_VERSION)?;
        file.check(&path.display().to_string())?;
        Ok(file)
    }

    /// As [`GraphFile::read`], from text; `name` is used in messages.
    pub fn parse(text: &str, name: &str) -> Result<Self, GraphFileError> {
        let file: GraphFile = parse_versioned(text, name, GRAPH_FORMAT, GRAPH_VERSION)?;
        file.check(name)?;
        Ok(file)
    }

    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let text = serde_json::to_string(self).map_err(std::io::Error::other)?;
        super::write_atomically(path, text.as_bytes())
    }

    /// Adds `key`'s value, or replaces the one it has.
    pub fn insert(&mut self, key: Key, value: &Value) {
        if let Some(value) = ValueRecord::from_value(value) {
            let key = key.to_string();
            match self.variables.iter_mut().find(|v| v.key == key) {
                Some(existing) => existing.value = value,
                None => self.variables.push(VariableRecord { key, value }),
            }
        }
    }

    pub fn add(
        &mut self,
        kind: FactorKind,
        keys: &[Key],
        measurement: Measurement,
        sigmas: Vec<f64>,
        kernel: Option<RobustKernel>,
    ) {
        self.factors.push(FactorRecord {
            kind: kind.name().to_string(),
            keys: keys.iter().map(|k| k.to_string()).collect(),
            measurement,
            sigmas,
            kernel: kernel.map(|k| k.spec()),
        });
    }

    /// The initial values.
    pub fn values(&self) -> Result<Values, GraphFileError> {
        let mut values = Values::new();
        for (i, v) in self.variables.iter().enumerate() {
            let key = Key::parse(&v.key)
                .ok_or_else(|| self.invalid(format!("variable {i}: bad key '{}'", v.key)))?;
            let value = v.value.to_value().ok_or_else(|| {
                self.invalid(format!(
                    "variable {}: a number is not finite or a normal/quaternion is zero",
                    v.key
                ))
            })?;
            if values.insert_value(key, value).is_some() {
                return Err(self.invalid(format!("variable {} appears twice", v.key)));
            }
        }
        Ok(values)
    }

    fn invalid(&self, what: String) -> GraphFileError {
        GraphFileError::Invalid {
            path: String::new(),
            what,
        }
    }

    /// The factors the selection keeps, as a graph.
    pub fn to_graph(&self, selection: &GraphSelection) -> Result<FactorGraph, GraphFileError> {
        let mut graph = FactorGraph::new();
        for (i, record) in self.factors.iter().enumerate() {
            let kind = FactorKind::from_name(&record.kind).ok_or_else(|| {
                self.invalid(format!("factor {i}: unknown kind '{}'", record.kind))
            })?;
            if selection.disabled.contains(&kind) {
                continue;
            }
            let factor = record_factor::factor(&self.cameras, record)
                .map_err(|e| self.invalid(format!("factor {i} ({kind}): {e}")))?;
            let noise = NoiseModel::diagonal(&record.sigmas)
                .map_err(|e| self.invalid(format!("factor {i} ({kind}): {e}")))?;
            let mut kernel = match &record.kernel {
                Some(spec) => Some(
                    RobustKernel::parse(spec)
                        .map_err(|e| self.invalid(format!("factor {i} ({kind}): {e}")))?,
                ),
                None => None,
            };
            if let Some((_, k)) = selection.kernels.iter().rev().find(|(k, _)| *k == kind) {
                kernel = *k;
            }
            if noise.dim() != factor.residual_dim() {
                return Err(self.invalid(format!(
                    "factor {i} ({kind}): {} sigmas for a residual of {}",
                    noise.dim(),
                    factor.residual_dim()
                )));
            }
            graph.add_boxed(factor, noise, kernel, kind);
        }
        Ok(graph)
    }

    /// Checks everything `to_graph` and `values` would, naming the file.
    pub fn check(&self, name: &str) -> Result<(), GraphFileError> {
        let rename = |e: GraphFileError| match e {
            GraphFileError::Invalid { what, .. } => GraphFileError::Invalid {
                path: name.into(),
                what,
            },
            other => other,
        };
        let values = self.values().map_err(rename)?;
        let graph = self.to_graph(&GraphSelection::default()).map_err(rename)?;
        for (i, entry) in graph.entries().iter().enumerate() {
            if let Some(k) = entry.factor.keys().iter().find(|k| !values.contains(**k)) {
                return Err(GraphFileError::Invalid {
                    path: name.into(),
                    what: format!(
                        "factor {i} ({}) uses {k}, which has no initial value",
                        entry.kind
                    ),
                });
            }
        }
        Ok(())
    }
}
