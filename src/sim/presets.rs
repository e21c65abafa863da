//! The named scenario presets: `conventional`, `organic`, `windy`, `consistent`.
//!
//! - `conventional`: the defaults of [`Scenario`] — few weeds, 12 % misses, 5 % weed
//!   tracks and 5 % mis-associated boxes, leaf occlusion, 1.5 % odometry scale error.
//! - `organic`: heavy weeds (8 stems/m), 25 % weed-stem detections, 30 %
//!   mis-associated boxes, 18 % misses, more and larger occlusions, 30 % match
//!   outliers (calibrated to the paper's organic ε1, see `organic`).
//! - `windy`: the conventional field with stalks swaying 2° (weeds 4°) over 1.5 s,
//!   5 px edge jitter, 15 % misses, 10 % match outliers and 20 % moving-leaf matches.
//! - `consistent`: nothing the backend does not model, every noise drawn from the
//!   Gaussian its record reports — straight parallel rows on one tilted plane, no
//!   lean, sway, weeds, occlusion, drift or false positives, box centres on the exact
//!   axis projection plus N(0, σ²), unbiased random misses, both rows seen, an
//!   accelerometer without bias.

use super::{Scenario, SimError};

impl Scenario {
    /// The preset names, in the order `rowslam simulate --help` lists them.
    pub const PRESETS: [&'static str; 4] = ["conventional", "organic", "windy", "consistent"];

    /// The named preset; [`SimError::UnknownPreset`] lists the known ones.
    ///
    /// ```
    /// use rowslam::sim::Scenario;
    /// let organic = Scenario::preset("organic").unwrap();
    /// assert!(organic.weeds.per_m > Scenario::preset("conventional").unwrap().weeds.per_m);
    /// assert!(Scenario::preset("orgnic").is_err());
    /// ```
    pub fn preset(name: &str) -> Result<Scenario, SimError> {
        let mut s = Scenario::default();
        match name {
            "conventional" => {}
            "organic" => organic(&mut s),
            "windy" => windy(&mut s),
            "consistent" => consistent(&mut s),
            _ => {
                return Err(SimError::UnknownPreset {
                    name: name.to_string(),
                    known: Scenario::PRESETS.join(", "),
                })
            }
        }
        s.preset = name.to_string();
        s.render = crate::sim::render::RenderParams::for_preset(name);
        Ok(s)
    }
}

fn organic(s: &mut Scenario) {
    s.field.gap_probability = 0.06;
    s.weeds.per_m = 8.0;
    s.detector.miss_rate = 0.18;
    s.detector.weed_track_rate = 0.25;
    // Calibrated so the paper configuration's ε1 lands near the paper's organic
    // figure (3.5 cm, Table III): weed stems among the stalks pull tracks onto the
    // wrong stem and put features off the corn plane inside the boxes.
    s.detector.mis_association_rate = 0.3;
    s.detector.occlusion_rate = 0.25;
    s.detector.occlusion_max_fraction = 0.7;
    s.features.outlier_fraction = 0.3;
}

fn windy(s: &mut Scenario) {
    s.wind.sway_deg = 2.0;
    s.wind.period_s = 1.5;
    s.detector.edge_jitter_px = 5.0;
    s.detector.miss_rate = 0.15;
    s.features.outlier_fraction = 0.1;
    s.features.leaf_fraction = 0.2;
}

fn consistent(s: &mut Scenario) {
    let f = &mut s.field;
    f.slope_deg = 3.0;
    f.slope_azimuth_deg = 30.0;
    f.undulation_amplitude_m = 0.0;
    f.curvature_amplitude_m = 0.0;
    f.lean_sd_deg = 0.0;
    f.lean_max_deg = 0.0;
    s.weeds.per_m = 0.0;
    s.wind.sway_deg = 0.0;
    s.cameras.side_cameras = 2;
    let o = &mut s.odometry;
    o.noise_scale = 1.0;
    o.scale_error = 0.0;
    o.scale_random_walk_per_sqrt_m = 0.0;
    o.yaw_drift_rad_per_m = 0.0;
    o.yaw_drift_random_walk = 0.0;
    let d = &mut s.detector;
    d.exact_centres = true;
    d.miss_rate = 0.1;
    d.miss_burst_frames = 1.0;
    d.weed_track_rate = 0.0;
    d.mis_association_rate = 0.0;
    d.occlusion_rate = 0.0;
    d.track_break_frames = 0;
    s.features.outlier_fraction = 0.0;
    s.features.leaf_fraction = 0.0;
    // A bias tilts every gravity observation alike: not white, so not here.
    s.imu.accel_bias_sd = 0.0;
    s.imu.accel_random_walk = 0.0;
}
