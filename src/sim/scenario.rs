//! `Scenario`: every parameter of a simulated field run, in sections that mirror
//! `RUN/scenario.toml`.
//!
//! Units are in the names (`_m` metres, `_deg` degrees, `_rad` radians, `_px`
//! pixels, `_hz`, `_s`, `_mps`); rates and probabilities are fractions in [0, 1].
//! The defaults are the `conventional` preset. Sources of the defaults:
//! - **DESIGN** — `DESIGN.md`, "Field numbers the simulator should default to";
//! - **paper** — the ROW-SLAM paper (`paper/row-slam.tex`): D435 cameras, rover at
//!   ≈0.3 m/s, mid-season fields in Minnesota, a row ≈70 cm wide;
//! - **TerraSentia** — `data/field/terrasentia_calib/sensor_parameters.txt`: the
//!   under-canopy rover's IMU noise densities and wheel geometry.
//!
//! World frame: local ENU at the field origin, z up, the rows along +x, the rover's
//! row centre line near y = 0; the right row (−1) at y ≈ −row_spacing/2.

use serde::{Deserialize, Serialize};

use crate::frontend::Intrinsics;

/// All parameters of one simulated run (one TOML document).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// The preset these parameters started from (`conventional`, `organic`, `windy`,
    /// `consistent`); a scenario file is read on top of it.
    pub preset: String,
    pub run: RunParams,
    pub field: FieldParams,
    pub weeds: WeedParams,
    pub wind: WindParams,
    pub rover: RoverParams,
    pub cameras: CameraParams,
    pub odometry: OdometryParams,
    pub prior: PriorParams,
    pub planes: PlaneParams,
    pub detector: DetectorParams,
    pub features: FeatureParams,
    pub gnss: GnssParams,
    pub imu: ImuParams,
    /// How rendered runs look (`simulate --render`).
    pub render: crate::sim::render::RenderParams,
}

/// `[run]`: how long the row is, where the run starts and how often keyframes come.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunParams {
    /// Row length with stalks (m): stalks stand at x ∈ [0, length_m]. Default 30 m,
    /// a typical measured test row.
    pub length_m: f64,
    /// The rover starts this far before the row (x = −headland_m) and ends this far
    /// after it (m); GNSS is only received there. Default 2 m.
    pub headland_m: f64,
    /// Shift (m) added to every world-frame quantity at the end (truth, prior, GNSS),
    /// e.g. [500, 0, 0] to test far-from-origin conditioning; draws do not depend on
    /// it. Default [0, 0, 0].
    pub offset: [f64; 3],
    /// Keyframe rate (Hz). The cameras run at 30 Hz (paper); every fifth frame is a
    /// keyframe: default 6 Hz (5 cm of travel at 0.3 m/s).
    pub keyframe_rate_hz: f64,
    /// Rover speed along the row (m/s). Default 0.3 (paper: "around 0.3 m/s").
    pub speed_mps: f64,
}

/// `[field]`: the ground, the two rows bounding the rover's row, and their stalks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FieldParams {
    /// Field origin (deg, deg, m): where the local ENU frame sits on the globe.
    /// Default 44.98° N, 93.18° W, 290 m (St Paul, Minnesota; the paper's fields
    /// are in Minnesota).
    pub latitude_deg: f64,
    pub longitude_deg: f64,
    pub altitude_m: f64,
    /// Distance between the two rows (m), along the corn-plane normal. Default
    /// 0.76 m (30 in; DESIGN).
    pub row_spacing_m: f64,
    /// Planting distance along the row (m): mean and standard deviation. Default
    /// 0.17 ± 0.03 m (DESIGN: 15–20 cm apart).
    pub stalk_spacing_mean_m: f64,
    pub stalk_spacing_sd_m: f64,
    /// Probability that a planting position stays empty (a gap). Default 0.04
    /// (DESIGN: "some gaps").
    pub gap_probability: f64,
    /// Probability that a planting position holds two stalks (a double). Default
    /// 0.03 (DESIGN: "and doubles").
    pub double_probability: f64,
    /// The second stalk of a double stands up to this far along the row (m), at
    /// least 1 cm. Default 0.05 m.
    pub double_offset_max_m: f64,
    /// Standard deviation (m) of a stalk's offset from its row line along the
    /// corn-plane normal (Gaussian). Default 0.025 m (DESIGN: 2–3 cm).
    pub lateral_scatter_m: f64,
    /// Standard deviation (m) of a stalk's ground point off the ground surface along
    /// its normal (clods, residue). Default 0.01 m (the model's stalk-on-ground σ).
    pub ground_roughness_m: f64,
    /// Stalk diameter range (m), uniform. Default 0.015–0.03 m (DESIGN).
    pub diameter_min_m: f64,
    pub diameter_max_m: f64,
    /// Lean of a stalk from its ground normal: |N(0, lean_sd_deg)| cut at
    /// lean_max_deg (deg), toward a uniform azimuth. Default sd 4°, max 8° (DESIGN:
    /// lean up to ~5–10°).
    pub lean_sd_deg: f64,
    pub lean_max_deg: f64,
    /// Stalk height above its ground point (m): mean and sd, at least 0.2 m.
    /// Default 1.0 ± 0.2 m (mid-season, V5–V12 in the paper); the side camera only
    /// sees the lowest ≈0.2 m. This is the V8 height: `render.growth_stage`
    /// scales it ([`crate::sim::scene::stage_height_factor`]).
    pub height_mean_m: f64,
    pub height_sd_m: f64,
    /// Steepest ground slope (deg) and the azimuth it rises toward (deg, from +x
    /// toward +y). Default 2° toward 30°.
    pub slope_deg: f64,
    pub slope_azimuth_deg: f64,
    /// Ground undulation z += A·sin(kx + φ)·cos(ky + ψ), k = 2π/wavelength
    /// (m, m). Default 0.02 m over 6 m.
    pub undulation_amplitude_m: f64,
    pub undulation_wavelength_m: f64,
    /// Row curvature: the row centre line is y = A·sin(2πx/wavelength + φ) (m, m).
    /// Default 0.05 m over 25 m (gently bending, hand-driven planter rows).
    pub curvature_amplitude_m: f64,
    pub curvature_wavelength_m: f64,
}

/// `[weeds]`: weed stems near the rows (false-positive detector tracks, occluders).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WeedParams {
    /// Weed stems per metre of each row (Poisson). Default 0.5 (conventional,
    /// herbicide-treated); the organic preset has 8 (DESIGN: organic fields far more).
    pub per_m: f64,
    /// Standard deviation (m) of a weed's offset from the row line, cut at
    /// ±0.3·row_spacing. Default 0.12 m.
    pub lateral_sd_m: f64,
    /// Weed stem height range (m), uniform. Default 0.1–0.5 m.
    pub height_min_m: f64,
    pub height_max_m: f64,
    /// Weed stem diameter range (m), uniform. Default 3–8 mm.
    pub diameter_min_m: f64,
    pub diameter_max_m: f64,
    /// Weed lean from the ground normal, uniform up to this (deg). Default 20°.
    pub lean_max_deg: f64,
}

/// `[wind]`: sway of stalks (and, twice as much, weeds) between frames.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindParams {
    /// Sway amplitude (deg) of a stalk's axis about its ground point, scaled per
    /// stalk by U(0.5, 1.5), with a random phase. Default 0 (calm); windy: 2°.
    pub sway_deg: f64,
    /// Sway period (s). Default 2 s.
    pub period_s: f64,
    /// Direction the wind pushes toward (deg, from +x toward +y). Default 45°.
    pub azimuth_deg: f64,
}

/// `[rover]`: how the driver's path wobbles about the row centre line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoverParams {
    /// Lateral wobble amplitude (m) and period (s). Default 0.02 m over 8 s (the
    /// TerraSentia's 0.26 m wheel track leaves ≈0.25 m each side in a 0.76 m row).
    pub lateral_wobble_m: f64,
    pub lateral_period_s: f64,
    /// Heading wobble about the path tangent (deg) and its period (s), as a
    /// skid-steered rover crabs. Default 1.5° over 5 s.
    pub yaw_wobble_deg: f64,
    pub yaw_period_s: f64,
}

/// `[cameras]`: where the front and side cameras sit on the body (x forward, y
/// left, z up; the body origin is on the ground under the rover's centre).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraParams {
    /// Front camera position on the body (m). Default [0.2, 0, 0.3].
    pub front_position_m: [f64; 3],
    /// Front camera tilt below the horizon (deg). Default 18°: the optical axis meets
    /// the ground ≈0.9 m ahead, where the ground plane and corn line are fitted.
    pub front_tilt_deg: f64,
    /// Side cameras: 1 = the right row only (camera `side`, as in the paper), 2 =
    /// both rows (`side` and `side_left`). Default 1.
    pub side_cameras: u32,
    /// Horizontal distance (m) from a side camera to the row it faces. Default
    /// 0.35 m (DESIGN: 0.3–0.4 m, near the D435's minimum depth).
    pub side_distance_m: f64,
    /// Side camera height (m) and position along the body x axis (m). Default
    /// 0.2 m, 0 m.
    pub side_height_m: f64,
    pub side_x_m: f64,
    /// Side camera tilt below the horizon (deg). Default 20°: the image spans from
    /// the ground 0.23 m out to just above the camera's height, so the stalks' ground
    /// contact and lowest ≈0.2 m are in view at 0.35 m.
    pub side_tilt_deg: f64,
    /// Intrinsics of the front and side cameras. Default RealSense D435 colour at
    /// 640×480 (paper: D435 front and side cameras).
    pub front_intrinsics: Intrinsics,
    pub side_intrinsics: Intrinsics,
    /// The back camera (rendered runs only): at `back_position_m` on the body,
    /// looking along body −x tilted down by `back_tilt_deg` at the ground; its IMU
    /// sits in its optical frame.
    pub back_position_m: [f64; 3],
    pub back_tilt_deg: f64,
    pub back_intrinsics: Intrinsics,
}

/// `[odometry]`: keyframe-to-keyframe motion from ground-facing visual SLAM.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OdometryParams {
    /// Reported 1-σ per keyframe step on the tangent (ω rad, ρ m). Default
    /// [7e-4, 7e-4, 7e-4, 1e-3, 1e-3, 1e-3]: rotation from the TerraSentia gyro,
    /// 1.6e-4 rad/√s inflated 10× (its authors' advice) over a 1/6 s step; translation
    /// ≈2 % of the 5 cm step (DESIGN: 1–2 % of distance).
    pub sigmas: [f64; 6],
    /// The white noise actually drawn, as a multiple of `sigmas`. Default 1.
    pub noise_scale: f64,
    /// Scale error of the translation (fraction), with a random sign per run.
    /// Default 0.015 (DESIGN: 1–2 % of distance travelled).
    pub scale_error: f64,
    /// Random walk of the scale error (fraction per √m). Default 0.002.
    pub scale_random_walk_per_sqrt_m: f64,
    /// Heading drift (rad per metre travelled), with a random sign per run. Default
    /// 3e-4 (DESIGN: a slow heading drift; ≈0.6° over a 34 m run).
    pub yaw_drift_rad_per_m: f64,
    /// Random walk of the heading drift rate (rad/m per √m). Default 1e-4.
    pub yaw_drift_random_walk: f64,
}

/// `[prior]`: the prior on the first pose (where the rover enters the row).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PriorParams {
    /// 1-σ on the tangent (ω rad, ρ m); the prior is truth·Exp(N(0, σ²)). Default
    /// [0.01, 0.01, 0.02, 0.02, 0.02, 0.02] (a headland RTK fix and a levelled IMU).
    pub sigmas: [f64; 6],
}

/// `[planes]`: the front camera's ground-plane and corn-line observations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaneParams {
    /// The local ground plane is taken this far ahead of the body origin (m).
    /// Default 1.0 m (where the front camera's RANSAC plane lies).
    pub lookahead_m: f64,
    /// 1-σ of the ground normal's direction (rad, per tangent axis) and of d (m).
    /// Default 0.015 rad, 0.01 m (RANSAC + PCA on a metre of ground).
    pub ground_sigma_normal_rad: f64,
    pub ground_sigma_d_m: f64,
    /// 1-σ of the corn-line direction (rad, per tangent axis). Default 0.02 rad.
    pub corn_line_sigma_rad: f64,
}

/// `[detector]`: side-camera stalk boxes, misses, false positives and tracks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectorParams {
    /// The box-centre 1-σ the detector reports (px). Default 3 px (DESIGN: a few px).
    pub sigma_px: f64,
    /// 1-σ of each box edge's jitter (px) when boxes bound the silhouette.
    /// Default 3 px (centre jitter 3/√2 ≈ 2.1 px per axis).
    pub edge_jitter_px: f64,
    /// true: every box is centred on the exact projection of its stalk's axis plus
    /// N(0, sigma_px²) per axis, with no occlusion (the consistent preset); false:
    /// boxes bound the visible silhouette of the stalk, edges jittered.
    pub exact_centres: bool,
    /// Fraction of visible stalk-frames missed. Default 0.12 (DESIGN: 10–20 %).
    pub miss_rate: f64,
    /// Mean length of a run of misses (frames, ≥ 1): misses follow a two-state
    /// Markov chain per stalk. Default 2.
    pub miss_burst_frames: f64,
    /// Weed stems detected as stalks, as a fraction of all detections (whole
    /// tracks of their own, label none). Default 0.05 (DESIGN: 10–20 % false
    /// positives, split between the two kinds).
    pub weed_track_rate: f64,
    /// Boxes inside a real stalk's track that cover a neighbouring stalk or weed
    /// instead, as a fraction of all detections. Default 0.05.
    pub mis_association_rate: f64,
    /// Fraction of visible stalk-frames with a leaf hiding part of the stalk (the
    /// box covers only the visible part), in episodes of `occlusion_frames` mean
    /// length, hiding up to `occlusion_max_fraction` of the box from one side.
    /// Default 0.1, 3 frames, 0.6 (DESIGN: boxes that cover only the visible part).
    pub occlusion_rate: f64,
    pub occlusion_frames: f64,
    pub occlusion_max_fraction: f64,
    /// A track is split into a new ID after a miss of at least this many frames; 0
    /// never splits. Default 3 (a SORT tracker's max_age at 6 Hz).
    pub track_break_frames: u32,
    /// Stalks farther than this from the side camera (m, depth) are not detected.
    /// Default 1.0 m: the near row only.
    pub max_range_m: f64,
    /// Boxes narrower or shorter than this (px) after clipping are dropped. Default
    /// 4 px.
    pub min_box_px: f64,
}

/// `[features]`: SIFT-like pixel matches inside boxes between side frames.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureParams {
    /// Matches drawn per object seen in both frames of a pair. Default 10.
    pub matches_per_box: u32,
    /// 1-σ pixel noise of each matched point (px). Default 1 px (SIFT keypoints).
    pub pixel_sigma_px: f64,
    /// Fraction of matches that are random pairs of points inside boxes. Default
    /// 0.05 (after the paper's cross-check and ratio test).
    pub outlier_fraction: f64,
    /// Fraction of matches on leaves near a stalk that moved between the frames, by
    /// N(0, leaf_motion_m²) per axis. Default 0 (calm); windy 0.2 and 2 cm.
    pub leaf_fraction: f64,
    pub leaf_motion_m: f64,
    /// Frame pairs (i, i + g) of each side camera are matched for each g. Default
    /// [1, 2, 3].
    pub frame_gaps: Vec<u32>,
}

/// `[gnss]`: RTK fixes of the body origin, only in the headlands.
/// The back camera's IMU on `/back/imu` (rendered runs), united at the gyro rate.
/// Noise densities are continuous-time: white noise σ·√rate per sample, bias
/// random walk σ·√dt per sample; each bias starts at N(0, bias_sd²) per axis.
/// **TerraSentia** ZED IMU (gyro 1.64e-4 rad/s/√Hz, 6.98e-6 rad/s²/√Hz; accel
/// 1.45e-3 m/s²/√Hz, 3.45e-5 m/s³/√Hz), inflated 10× as its authors advise.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuParams {
    pub rate_hz: f64,
    pub gyro_noise_density: f64,
    pub gyro_random_walk: f64,
    pub gyro_bias_sd: f64,
    pub accel_noise_density: f64,
    pub accel_random_walk: f64,
    pub accel_bias_sd: f64,
    pub gravity_mps2: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GnssParams {
    /// 1-σ per axis (m). Default 0.02 m (DESIGN: headland RTK ≈2 cm).
    pub sigma_m: f64,
    /// Fix rate (Hz); a fix lands on the first keyframe of each epoch. Default 1 Hz.
    pub rate_hz: f64,
}

impl Default for Scenario {
    /// The `conventional` preset.
    fn default() -> Self {
        Scenario {
            preset: "conventional".to_string(),
            run: RunParams {
                length_m: 30.0,
                headland_m: 2.0,
                offset: [0.0; 3],
                keyframe_rate_hz: 6.0,
                speed_mps: 0.3,
            },
            field: FieldParams {
                latitude_deg: 44.98,
                longitude_deg: -93.18,
                altitude_m: 290.0,
                row_spacing_m: 0.76,
                stalk_spacing_mean_m: 0.17,
                stalk_spacing_sd_m: 0.03,
                gap_probability: 0.04,
                double_probability: 0.03,
                double_offset_max_m: 0.05,
                lateral_scatter_m: 0.025,
                ground_roughness_m: 0.01,
                diameter_min_m: 0.015,
                diameter_max_m: 0.03,
                lean_sd_deg: 4.0,
                lean_max_deg: 8.0,
                height_mean_m: 1.0,
                height_sd_m: 0.2,
                slope_deg: 2.0,
                slope_azimuth_deg: 30.0,
                undulation_amplitude_m: 0.02,
                undulation_wavelength_m: 6.0,
                curvature_amplitude_m: 0.05,
                curvature_wavelength_m: 25.0,
            },
            weeds: WeedParams {
                per_m: 0.5,
                lateral_sd_m: 0.12,
                height_min_m: 0.1,
                height_max_m: 0.5,
                diameter_min_m: 0.003,
                diameter_max_m: 0.008,
                lean_max_deg: 20.0,
            },
            wind: WindParams {
                sway_deg: 0.0,
                period_s: 2.0,
                azimuth_deg: 45.0,
            },
            rover: RoverParams {
                lateral_wobble_m: 0.02,
                lateral_period_s: 8.0,
                yaw_wobble_deg: 1.5,
                yaw_period_s: 5.0,
            },
            cameras: CameraParams {
                front_position_m: [0.2, 0.0, 0.3],
                front_tilt_deg: 18.0,
                side_cameras: 1,
                side_distance_m: 0.35,
                side_height_m: 0.2,
                side_x_m: 0.0,
                side_tilt_deg: 20.0,
                front_intrinsics: Intrinsics::d435_640x480(),
                side_intrinsics: Intrinsics::d435_640x480(),
                back_position_m: [-0.25, 0.0, 0.35],
                back_tilt_deg: 50.0,
                back_intrinsics: Intrinsics::d435_640x480(),
            },
            odometry: OdometryParams {
                sigmas: [7e-4, 7e-4, 7e-4, 1e-3, 1e-3, 1e-3],
                noise_scale: 1.0,
                scale_error: 0.015,
                scale_random_walk_per_sqrt_m: 0.002,
                yaw_drift_rad_per_m: 3e-4,
                yaw_drift_random_walk: 1e-4,
            },
            prior: PriorParams {
                sigmas: [0.01, 0.01, 0.02, 0.02, 0.02, 0.02],
            },
            planes: PlaneParams {
                lookahead_m: 1.0,
                ground_sigma_normal_rad: 0.015,
                ground_sigma_d_m: 0.01,
                corn_line_sigma_rad: 0.02,
            },
            detector: DetectorParams {
                sigma_px: 3.0,
                edge_jitter_px: 3.0,
                exact_centres: false,
                miss_rate: 0.12,
                miss_burst_frames: 2.0,
                weed_track_rate: 0.05,
                mis_association_rate: 0.05,
                occlusion_rate: 0.1,
                occlusion_frames: 3.0,
                occlusion_max_fraction: 0.6,
                track_break_frames: 3,
                max_range_m: 1.0,
                min_box_px: 4.0,
            },
            features: FeatureParams {
                matches_per_box: 10,
                pixel_sigma_px: 1.0,
                outlier_fraction: 0.05,
                leaf_fraction: 0.0,
                leaf_motion_m: 0.02,
                frame_gaps: vec![1, 2, 3],
            },
            gnss: GnssParams {
                sigma_m: 0.02,
                rate_hz: 1.0,
            },
            imu: ImuParams {
                rate_hz: 200.0,
                gyro_noise_density: 1.64e-3,
                gyro_random_walk: 6.98e-5,
                gyro_bias_sd: 2e-3,
                accel_noise_density: 1.45e-2,
                accel_random_walk: 3.45e-4,
                accel_bias_sd: 3e-2,
                gravity_mps2: 9.81,
            },
            render: crate::sim::render::RenderParams::default(),
        }
    }
}

impl Scenario {
    /// Keyframes of the run: from x = −headland to x = length + headland at speed.
    pub fn keyframe_count(&self) -> usize {
        let run = &self.run;
        let steps = (run.length_m + 2.0 * run.headland_m) / run.speed_mps * run.keyframe_rate_hz;
        (steps + 1e-9).floor().max(0.0) as usize + 1
    }
}
