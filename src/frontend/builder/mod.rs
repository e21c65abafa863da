//! The builder: the one place where measurements become factors.
//!
//! [`build_factors`] turns a run's [`Measurements`] into the records of a graph
//! file, one stage after another, each in its own module:
//!
//! 1. [`validate`]: every measurement and option is checked before anything is built;
//! 2. [`motion`]: the first-pose prior, the odometry (and its scale `k0`), and from
//!    the odometry chain the plane segment of each keyframe (`segment_m` of path:
//!    rows bend and fields tilt);
//! 3. [`planes`]: the front camera's ground-plane and corn-line observations;
//! 4. [`motion`] again: GNSS fixes and gravity directions;
//! 5. [`stalks`]: stalks S(j), one per track of ≥ `min_track_length` boxes;
//! 6. [`sfm`]: the paper's SfM plane distances from the matched pixels.
//!
//! [`Factors::with_initial_values`] then adds the relations between planes and
//! stalks and the initial values: the paper's estimate ([`super::initializer`]),
//! from the raw odometry chain or from a start the caller solved (the solving
//! side's `mapping::build_graph` does both). Keys: keyframe poses X(i); ground
//! planes G(k) and corn planes P(k·n_sides + c) per segment k and side camera c.
//! Camera 0 of the file is the front camera, camera 1 + c side camera c.

mod initial_values;
mod motion;
mod options;
mod planes;
mod sfm;
mod stalks;
mod stem_axes;
mod validate;

use std::collections::BTreeMap;

pub use options::{BuilderOptions, SfmEstimator, DEFAULT_ODOMETRY_SCALE_SIGMA, ODOMETRY_SCALE};

use super::initializer::InitError;
use super::observations::Measurements;
use crate::graph::io::GraphFile;
use crate::graph::key::P;
use crate::graph::{Key, Values, SE3};

/// What the builder did with the measurements.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct BuildReport {
    pub keyframes: usize,
    pub segments: usize,
    pub stalks: usize,
    pub detections: usize,
    pub short_tracks_dropped: usize,
    pub sfm_estimates: usize,
    pub sfm_small_translation: usize,
    pub sfm_no_consensus: usize,
    /// Per side camera, the stems' median radius the SfM distances were moved
    /// back to the axes by (m); `None` where not estimated.
    pub stem_radius_m: Vec<Option<f64>>,
    /// The joint solve starts from the pose-graph solution.
    pub pose_graph_start: bool,
    /// The odometry's scale is a variable `k0`: asked for, and the run can tell
    /// it (GNSS fixes ≥ 5 m apart, or both rows with their spacing).
    pub odometry_scale_variable: bool,
}

#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum BuildError {
    #[error("no keyframes")]
    NoKeyframes,
    #[error("camera '{0}' has a bad mounting pose or intrinsics")]
    BadCamera(String),
    #[error("odometry record {index} ({from} → {to}) is not finite or names a keyframe outside 0..{keyframes}")]
    BadOdometry {
        index: usize,
        from: usize,
        to: usize,
        keyframes: usize,
    },
    #[error("the first-pose prior is not finite or has a 1-σ that is not positive")]
    BadPrior,
    #[error("{what} {index}: {why}")]
    BadRecord {
        what: &'static str,
        index: usize,
        why: String,
    },
    #[error("builder options: {0}")]
    BadOptions(String),
    #[error("the graph the builder made does not check: {0}")]
    Graph(String),
    #[error("initializer: {0}")]
    Init(InitError),
}

impl From<InitError> for BuildError {
    fn from(e: InitError) -> Self {
        BuildError::Init(e)
    }
}

/// The key of corn plane (segment k, side camera c).
pub fn corn_key(k: u64, c: usize, sides: usize) -> Key {
    P(k * sides as u64 + c as u64).key()
}

/// Where the keyframes and stalks of a run sit: what the relations and the
/// initial values are laid out by.
#[derive(Clone, Debug)]
struct Layout {
    /// Plane segment of each keyframe.
    segment: Vec<u64>,
    /// Each stalk's segment and side camera.
    stalk_segment: BTreeMap<Key, (u64, usize)>,
    sides: usize,
}

/// Every measurement's factor record, before the relations and initial values.
#[derive(Clone, Debug)]
pub struct Factors {
    /// The records so far (and `k0`'s value, 0, when the scale is a variable).
    pub file: GraphFile,
    pub report: BuildReport,
    /// The keyframe poses that chaining the odometry from the prior gives.
    pub chain: Vec<SE3>,
    layout: Layout,
}

/// Stages 1–6: the records of every measurement.
pub fn build_factors(m: &Measurements, options: &BuilderOptions) -> Result<Factors, BuildError> {
    validate::check(m, options)?;
    let sides = m.sides.len();
    let mut cameras = vec![m.front.clone()];
    cameras.extend(m.sides.iter().cloned());
    let mut file = GraphFile::new(cameras, options.row_spacing_m);
    file.keyframe_stamps = m.keyframe_stamps.clone();
    let mut report = BuildReport {
        keyframes: m.keyframe_stamps.len(),
        ..Default::default()
    };
    let (chain, segment) = motion::add_odometry(&mut file, m, options)?;
    report.segments = segment.last().map_or(0, |k| *k as usize + 1);
    report.odometry_scale_variable = file
        .factors
        .iter()
        .any(|r| r.kind == crate::graph::FactorKind::OdometryScale.name());
    planes::add_plane_observations(&mut file, m, &segment);
    motion::add_gnss_and_gravity(&mut file, m, options);
    let stem_up = stem_axes::stem_up_in_body(&file, m, &chain, &segment)?;
    let stalk_segment =
        stalks::add_detections(&mut file, m, options, &segment, &stem_up, &mut report);
    sfm::add_plane_distances(
        &mut file,
        m,
        options,
        &chain,
        &segment,
        &stem_up,
        &mut report,
    )?;
    Ok(Factors {
        file,
        report,
        chain,
        layout: Layout {
            segment,
            stalk_segment,
            sides,
        },
    })
}

impl Factors {
    /// Stage 7: the relations between planes and stalks and every initial value,
    /// from the paper's estimate. With `start` (a solution of the motion factors
    /// alone, keyed by x and k keys) the estimate is made from its poses and the
    /// odometry scale takes its value; without, from the odometry chain.
    pub fn with_initial_values(
        self,
        start: Option<&Values>,
        options: &BuilderOptions,
    ) -> Result<(GraphFile, BuildReport), BuildError> {
        initial_values::add(self, start, options)
    }
}
