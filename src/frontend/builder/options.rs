//! The builder's settings: the σ of every relation, the kernels, the SfM
//! estimator and the optional variables (odometry scale, extrinsics).

use crate::frontend::convex_distance::ConvexOptions;
use crate::frontend::cut_boxes::CutBoxes;
use crate::frontend::sfm_distance::SfmOptions;
use crate::graph::RobustKernel;

#[derive(Clone, Debug, PartialEq)]
pub struct BuilderOptions {
    /// Length of path per plane segment (m); `f64::INFINITY` for one plane per side.
    /// With `segments_follow_bend`, the longest segment.
    pub segment_m: f64,
    /// Shorten the segments where the row bends, so a flat plane stays within
    /// 4 mm of it ([`crate::frontend::row_bend`]): at a 53 m radius ≈ 1.6 m; straight
    /// rows keep `segment_m`.
    pub segments_follow_bend: bool,
    /// Tracks with fewer boxes are left out (a single view has no parallax).
    pub min_track_length: usize,
    /// The field's nominal row spacing (m), for the parallel-planes factor.
    pub row_spacing_m: Option<f64>,
    /// 1-σ of a stalk off its corn plane (m): the lateral scatter of planting.
    pub stalk_on_plane_sigma: f64,
    /// 1-σ of a stalk's ground point off the ground plane (m).
    pub stalk_on_ground_sigma: f64,
    /// 1-σ of the corn plane's tilt from perpendicular to the ground (rad).
    pub perpendicular_sigma: f64,
    /// 1-σ of the two corn planes' normals (rad) and spacing (m).
    pub parallel_sigmas: [f64; 2],
    /// 1-σ of the change of a plane's normal (rad) and offset (m) between segments.
    pub smoothness_sigmas: [f64; 2],
    /// Floor on the SfM distance's 1-σ (m): its own estimate sees only the few
    /// stalks in view, whose lateral scatter (≈2.5 cm) it cannot average out.
    pub sfm_sigma_floor: f64,
    /// Default Cauchy(8): redescending, so boxes of a neighbouring stalk or weed
    /// that the tracker put in the wrong track lose their pull (Huber's stays).
    /// Its width is 8σ because a true box's centre scatters far more than its
    /// edges' 3 px jitter (occlusion, lean, sway; the mean whitened residual at the
    /// solution is ≈ 3σ): with Cauchy(3) a typical inlier sat at the kernel's knee,
    /// where IRLS over-states the curvature, and long rows converged slowly
    /// (docs/results/field-scale.md).
    pub detection_kernel: Option<RobustKernel>,
    /// What a box cut by the image border measures: by default the uncut edge
    /// less half the track's width ([`crate::frontend::cut_boxes`]; ε1 0.67 → 0.59 cm on
    /// 30 m conventional rows, docs/CHANGELOG.md "Cut boxes measured from their uncut edge").
    pub cut_boxes: CutBoxes,
    pub sfm_kernel: Option<RobustKernel>,
    pub sfm: SfmOptions,
    /// Move each SfM distance from the stems' facing surface, where the
    /// features are, back to their axes: by π/4 of the stems' median radius,
    /// read from the boxes' widths ([`crate::frontend::stem_surface`]).
    pub stem_surface_offset: bool,
    /// With `Some(σ)`, the odometry's scale error is a variable `k0` (translation
    /// × (1 + k0)) with a zero-mean prior of this 1-σ where the run can tell the
    /// scale (GNSS fixes ≥ 5 m apart, or both rows with their spacing); `None`
    /// keeps it fixed at 0, as does a run that cannot tell it.
    /// Default 3 %: wheel odometry's scale is off by a percent or two, which over
    /// a long row the joint solve otherwise pays for by bending the trajectory
    /// (docs/results/field-scale.md).
    pub odometry_scale_sigma: Option<f64>,
    /// How each frame pair's d_p is estimated: the paper's RANSAC per pair, or
    /// the convex L1/Huber + total-variation fit of all pairs of a side at once.
    pub sfm_estimator: SfmEstimator,
    /// Refine each camera's mounting: an `e<camera>` variable (body_from_camera)
    /// in every camera factor, held near the calibration by an `extrinsic_prior`.
    pub refine_extrinsics: bool,
    /// 1-σ of that prior (ω rad, ρ m).
    pub extrinsic_sigmas: [f64; 6],
    /// Start the joint solve from the trajectory that the odometry, the prior and
    /// the GNSS fixes alone give (a pose-graph solve, `mapping::pose_graph_start`), with
    /// the stalks and planes placed from it by the paper's estimator; false
    /// starts from the raw odometry chain. The paper's own estimate
    /// (`--config paper`) always uses the raw chain.
    pub pose_graph_start: bool,
    /// Add a `gravity` factor at every keyframe with a gravity observation
    /// (roll and pitch from the accelerometer, [`crate::frontend::gravity`]). On by default:
    /// the wheel odometry's pitch drift otherwise bends a long row up or down by
    /// metres, which only the ground planes' weak curvature holds (docs/results/field-scale.md).
    pub gravity: bool,
}

/// The default 1-σ of the odometry's scale error `k0`.
pub const DEFAULT_ODOMETRY_SCALE_SIGMA: f64 = 0.03;

/// The odometry's scale error, when it is a variable.
pub const ODOMETRY_SCALE: crate::graph::TypedKey<f64> = crate::graph::TypedKey::new('k', 0);

/// The plane-distance estimator behind the `sfm_distance` records.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SfmEstimator {
    /// The paper's: one-point RANSAC and Gauss-Newton per frame pair.
    Ransac,
    /// [`crate::frontend::convex_distance`]: one offset per plane segment and side from
    /// every match of the side, evaluated at each pair's frame.
    Convex(ConvexOptions),
}

impl Default for BuilderOptions {
    fn default() -> Self {
        BuilderOptions {
            segment_m: 5.0,
            segments_follow_bend: true,
            min_track_length: 2,
            row_spacing_m: Some(0.76),
            stalk_on_plane_sigma: 0.03,
            stalk_on_ground_sigma: 0.01,
            perpendicular_sigma: 0.02,
            parallel_sigmas: [0.02, 0.03],
            smoothness_sigmas: [0.02, 0.01],
            sfm_sigma_floor: 0.025,
            detection_kernel: Some(RobustKernel::Cauchy(8.0)),
            cut_boxes: CutBoxes::UncutEdge,
            sfm_kernel: Some(RobustKernel::Huber(1.345)),
            sfm: SfmOptions::default(),
            stem_surface_offset: true,
            sfm_estimator: SfmEstimator::Ransac,
            odometry_scale_sigma: Some(DEFAULT_ODOMETRY_SCALE_SIGMA),
            refine_extrinsics: false,
            extrinsic_sigmas: [0.01; 6],
            pose_graph_start: true,
            gravity: true,
        }
    }
}
