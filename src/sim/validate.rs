//! `Scenario::validate`: the ranges every parameter must lie in.
//!
//! The first parameter out of range is reported by its dotted key, its value and
//! what was expected. NaN fails every check.

use super::{Scenario, SimError};
use crate::graph::Intrinsics;

/// The most keyframes a run may have (a 100 km row at the defaults).
const MAX_KEYFRAMES: usize = 2_000_000;
/// Samples one sensor may draw over a run (IMU, GNSS): more
/// is a parameter typo, not a field run, and would exhaust memory.
const MAX_SENSOR_SAMPLES: f64 = 1e8;

pub(crate) fn invalid(key: &str, value: impl std::fmt::Display, expected: &str) -> SimError {
    SimError::Invalid {
        key: key.to_string(),
        value: value.to_string(),
        expected: expected.to_string(),
    }
}

pub(crate) fn positive(key: &str, v: f64) -> Result<(), SimError> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(invalid(key, v, "expected a positive finite number"))
    }
}

fn non_negative(key: &str, v: f64) -> Result<(), SimError> {
    if v >= 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(invalid(key, v, "expected a finite number ≥ 0"))
    }
}

fn finite(key: &str, v: f64) -> Result<(), SimError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(invalid(key, v, "expected a finite number"))
    }
}

/// A fraction in [0, 1] (or [0, 1) when `open`).
fn rate(key: &str, v: f64, open: bool) -> Result<(), SimError> {
    let ok = v >= 0.0 && if open { v < 1.0 } else { v <= 1.0 };
    if ok {
        Ok(())
    } else if open {
        Err(invalid(key, v, "expected a fraction in [0, 1)"))
    } else {
        Err(invalid(key, v, "expected a fraction in [0, 1]"))
    }
}

pub(crate) fn within(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), SimError> {
    if v >= lo && v <= hi {
        Ok(())
    } else {
        Err(invalid(
            key,
            v,
            &format!("expected a number in [{lo}, {hi}]"),
        ))
    }
}

fn ordered(min_key: &str, min: f64, max_key: &str, max: f64) -> Result<(), SimError> {
    positive(min_key, min)?;
    if max >= min && max.is_finite() {
        Ok(())
    } else {
        Err(invalid(
            max_key,
            max,
            &format!("expected a finite number ≥ {min_key} = {min}"),
        ))
    }
}

fn intrinsics(key: &str, k: &Intrinsics) -> Result<(), SimError> {
    positive(&format!("{key}.fx"), k.fx)?;
    positive(&format!("{key}.fy"), k.fy)?;
    finite(&format!("{key}.cx"), k.cx)?;
    finite(&format!("{key}.cy"), k.cy)?;
    for (name, v) in [("width", k.width), ("height", k.height)] {
        if !(1..=100_000).contains(&v) {
            return Err(invalid(
                &format!("{key}.{name}"),
                v,
                "expected 1 to 100000 pixels",
            ));
        }
    }
    Ok(())
}

impl Scenario {
    /// Checks every parameter's range; the error names the first one outside.
    ///
    /// ```
    /// use rowslam::sim::Scenario;
    /// let mut s = Scenario::preset("organic").unwrap();
    /// assert!(s.validate().is_ok());
    /// s.detector.miss_rate = 1.5;
    /// assert!(s.validate().unwrap_err().to_string().contains("detector.miss_rate"));
    /// ```
    pub fn validate(&self) -> Result<(), SimError> {
        if !Scenario::PRESETS.contains(&self.preset.as_str()) {
            return Err(invalid(
                "preset",
                &self.preset,
                &format!("expected one of {}", Scenario::PRESETS.join(", ")),
            ));
        }
        self.validate_run()?;
        self.validate_field()?;
        self.validate_weeds_wind_rover()?;
        self.validate_cameras()?;
        self.validate_sensors()?;
        self.validate_imu()?;
        self.render.validate()?;
        self.validate_samples()?;
        self.validate_detector()?;
        self.validate_features()
    }

    fn validate_run(&self) -> Result<(), SimError> {
        let r = &self.run;
        within("run.length_m", r.length_m, 0.1, 10_000.0)?;
        within("run.headland_m", r.headland_m, 0.0, 1_000.0)?;
        for (i, v) in r.offset.iter().enumerate() {
            within(&format!("run.offset[{i}]"), *v, -1e7, 1e7)?;
        }
        positive("run.keyframe_rate_hz", r.keyframe_rate_hz)?;
        positive("run.speed_mps", r.speed_mps)?;
        let n = self.keyframe_count();
        if n > MAX_KEYFRAMES {
            return Err(invalid(
                "run.length_m",
                r.length_m,
                &format!("the run would have {n} keyframes, more than {MAX_KEYFRAMES}"),
            ));
        }
        Ok(())
    }

    fn validate_field(&self) -> Result<(), SimError> {
        let f = &self.field;
        within("field.latitude_deg", f.latitude_deg, -90.0, 90.0)?;
        within("field.longitude_deg", f.longitude_deg, -180.0, 180.0)?;
        finite("field.altitude_m", f.altitude_m)?;
        within("field.row_spacing_m", f.row_spacing_m, 0.1, 5.0)?;
        within(
            "field.stalk_spacing_mean_m",
            f.stalk_spacing_mean_m,
            0.01,
            10.0,
        )?;
        non_negative("field.stalk_spacing_sd_m", f.stalk_spacing_sd_m)?;
        rate("field.gap_probability", f.gap_probability, true)?;
        rate("field.double_probability", f.double_probability, false)?;
        within(
            "field.double_offset_max_m",
            f.double_offset_max_m,
            0.01,
            1.0,
        )?;
        non_negative("field.lateral_scatter_m", f.lateral_scatter_m)?;
        non_negative("field.ground_roughness_m", f.ground_roughness_m)?;
        ordered(
            "field.diameter_min_m",
            f.diameter_min_m,
            "field.diameter_max_m",
            f.diameter_max_m,
        )?;
        within("field.diameter_max_m", f.diameter_max_m, 0.0, 0.5)?;
        within("field.lean_sd_deg", f.lean_sd_deg, 0.0, 45.0)?;
        within("field.lean_max_deg", f.lean_max_deg, 0.0, 45.0)?;
        positive("field.height_mean_m", f.height_mean_m)?;
        non_negative("field.height_sd_m", f.height_sd_m)?;
        within("field.slope_deg", f.slope_deg, 0.0, 30.0)?;
        finite("field.slope_azimuth_deg", f.slope_azimuth_deg)?;
        non_negative("field.undulation_amplitude_m", f.undulation_amplitude_m)?;
        positive("field.undulation_wavelength_m", f.undulation_wavelength_m)?;
        non_negative("field.curvature_amplitude_m", f.curvature_amplitude_m)?;
        positive("field.curvature_wavelength_m", f.curvature_wavelength_m)?;
        Ok(())
    }

    fn validate_weeds_wind_rover(&self) -> Result<(), SimError> {
        let w = &self.weeds;
        within("weeds.per_m", w.per_m, 0.0, 1000.0)?;
        non_negative("weeds.lateral_sd_m", w.lateral_sd_m)?;
        ordered(
            "weeds.height_min_m",
            w.height_min_m,
            "weeds.height_max_m",
            w.height_max_m,
        )?;
        ordered(
            "weeds.diameter_min_m",
            w.diameter_min_m,
            "weeds.diameter_max_m",
            w.diameter_max_m,
        )?;
        within("weeds.lean_max_deg", w.lean_max_deg, 0.0, 60.0)?;
        within("wind.sway_deg", self.wind.sway_deg, 0.0, 30.0)?;
        positive("wind.period_s", self.wind.period_s)?;
        finite("wind.azimuth_deg", self.wind.azimuth_deg)?;
        let r = &self.rover;
        within(
            "rover.lateral_wobble_m",
            r.lateral_wobble_m,
            0.0,
            0.25 * self.field.row_spacing_m,
        )?;
        positive("rover.lateral_period_s", r.lateral_period_s)?;
        within("rover.yaw_wobble_deg", r.yaw_wobble_deg, 0.0, 30.0)?;
        positive("rover.yaw_period_s", r.yaw_period_s)?;
        Ok(())
    }

    fn validate_cameras(&self) -> Result<(), SimError> {
        let c = &self.cameras;
        for (i, v) in c.front_position_m.iter().enumerate() {
            within(&format!("cameras.front_position_m[{i}]"), *v, -10.0, 10.0)?;
        }
        within("cameras.front_tilt_deg", c.front_tilt_deg, -80.0, 80.0)?;
        if !(1..=2).contains(&c.side_cameras) {
            return Err(invalid(
                "cameras.side_cameras",
                c.side_cameras,
                "expected 1 (right row) or 2 (both rows)",
            ));
        }
        if !(c.side_distance_m > 0.05 && c.side_distance_m < self.field.row_spacing_m) {
            return Err(invalid(
                "cameras.side_distance_m",
                c.side_distance_m,
                &format!(
                    "expected more than 0.05 m and less than field.row_spacing_m = {}",
                    self.field.row_spacing_m
                ),
            ));
        }
        within("cameras.side_height_m", c.side_height_m, 0.01, 10.0)?;
        within("cameras.side_x_m", c.side_x_m, -10.0, 10.0)?;
        within("cameras.side_tilt_deg", c.side_tilt_deg, -80.0, 80.0)?;
        intrinsics("cameras.front_intrinsics", &c.front_intrinsics)?;
        intrinsics("cameras.side_intrinsics", &c.side_intrinsics)?;
        for (i, v) in c.back_position_m.iter().enumerate() {
            within(&format!("cameras.back_position_m[{i}]"), *v, -10.0, 10.0)?;
        }
        within("cameras.back_tilt_deg", c.back_tilt_deg, 0.0, 90.0)?;
        intrinsics("cameras.back_intrinsics", &c.back_intrinsics)
    }

    /// Each sensor's samples over the run within [`MAX_SENSOR_SAMPLES`].
    fn validate_samples(&self) -> Result<(), SimError> {
        let r = &self.run;
        let duration_s = (r.length_m + 2.0 * r.headland_m) / r.speed_mps;
        for (key, rate) in [
            ("imu.rate_hz", self.imu.rate_hz),
            ("gnss.rate_hz", self.gnss.rate_hz),
        ] {
            let samples = duration_s * rate;
            if !(samples <= MAX_SENSOR_SAMPLES) {
                return Err(invalid(
                    "run.speed_mps",
                    r.speed_mps,
                    &format!(
                        "a {duration_s:.3e} s run at {key} = {rate} draws {samples:.3e} samples, \
                         more than {MAX_SENSOR_SAMPLES:e}"
                    ),
                ));
            }
        }
        Ok(())
    }

    fn validate_imu(&self) -> Result<(), SimError> {
        let m = &self.imu;
        within("imu.rate_hz", m.rate_hz, 1.0, 10_000.0)?;
        for (key, v) in [
            ("imu.gyro_noise_density", m.gyro_noise_density),
            ("imu.gyro_random_walk", m.gyro_random_walk),
            ("imu.gyro_bias_sd", m.gyro_bias_sd),
            ("imu.accel_noise_density", m.accel_noise_density),
            ("imu.accel_random_walk", m.accel_random_walk),
            ("imu.accel_bias_sd", m.accel_bias_sd),
        ] {
            within(key, v, 0.0, 10.0)?;
        }
        within("imu.gravity_mps2", m.gravity_mps2, 0.0, 100.0)
    }

    fn validate_sensors(&self) -> Result<(), SimError> {
        let o = &self.odometry;
        for (i, v) in o.sigmas.iter().enumerate() {
            positive(&format!("odometry.sigmas[{i}]"), *v)?;
        }
        non_negative("odometry.noise_scale", o.noise_scale)?;
        within("odometry.scale_error", o.scale_error, 0.0, 0.5)?;
        non_negative(
            "odometry.scale_random_walk_per_sqrt_m",
            o.scale_random_walk_per_sqrt_m,
        )?;
        within(
            "odometry.yaw_drift_rad_per_m",
            o.yaw_drift_rad_per_m,
            0.0,
            0.1,
        )?;
        non_negative("odometry.yaw_drift_random_walk", o.yaw_drift_random_walk)?;
        for (i, v) in self.prior.sigmas.iter().enumerate() {
            positive(&format!("prior.sigmas[{i}]"), *v)?;
        }
        let p = &self.planes;
        positive("planes.lookahead_m", p.lookahead_m)?;
        within(
            "planes.ground_sigma_normal_rad",
            p.ground_sigma_normal_rad,
            1e-9,
            0.5,
        )?;
        positive("planes.ground_sigma_d_m", p.ground_sigma_d_m)?;
        within(
            "planes.corn_line_sigma_rad",
            p.corn_line_sigma_rad,
            1e-9,
            0.5,
        )?;
        positive("gnss.sigma_m", self.gnss.sigma_m)?;
        positive("gnss.rate_hz", self.gnss.rate_hz)
    }

    fn validate_detector(&self) -> Result<(), SimError> {
        let d = &self.detector;
        positive("detector.sigma_px", d.sigma_px)?;
        non_negative("detector.edge_jitter_px", d.edge_jitter_px)?;
        rate("detector.miss_rate", d.miss_rate, true)?;
        within("detector.miss_burst_frames", d.miss_burst_frames, 1.0, 1e6)?;
        // The chain enters a miss with probability rate/(1 − rate)/burst ≤ 1.
        if d.miss_rate / (1.0 - d.miss_rate) > d.miss_burst_frames {
            return Err(invalid(
                "detector.miss_burst_frames",
                d.miss_burst_frames,
                &format!(
                    "expected at least miss_rate/(1 − miss_rate) = {:.3} for miss_rate {}",
                    d.miss_rate / (1.0 - d.miss_rate),
                    d.miss_rate
                ),
            ));
        }
        rate("detector.weed_track_rate", d.weed_track_rate, true)?;
        rate(
            "detector.mis_association_rate",
            d.mis_association_rate,
            false,
        )?;
        if d.weed_track_rate + d.mis_association_rate >= 1.0 {
            return Err(invalid(
                "detector.mis_association_rate",
                d.mis_association_rate,
                "expected weed_track_rate + mis_association_rate < 1",
            ));
        }
        rate("detector.occlusion_rate", d.occlusion_rate, true)?;
        within("detector.occlusion_frames", d.occlusion_frames, 1.0, 1e6)?;
        if d.occlusion_rate / (1.0 - d.occlusion_rate) > d.occlusion_frames {
            return Err(invalid(
                "detector.occlusion_frames",
                d.occlusion_frames,
                "expected at least occlusion_rate/(1 − occlusion_rate)",
            ));
        }
        rate(
            "detector.occlusion_max_fraction",
            d.occlusion_max_fraction,
            false,
        )?;
        positive("detector.max_range_m", d.max_range_m)?;
        non_negative("detector.min_box_px", d.min_box_px)
    }

    fn validate_features(&self) -> Result<(), SimError> {
        let f = &self.features;
        if f.matches_per_box > 10_000 {
            return Err(invalid(
                "features.matches_per_box",
                f.matches_per_box,
                "expected at most 10000",
            ));
        }
        positive("features.pixel_sigma_px", f.pixel_sigma_px)?;
        rate("features.outlier_fraction", f.outlier_fraction, false)?;
        rate("features.leaf_fraction", f.leaf_fraction, false)?;
        if f.outlier_fraction + f.leaf_fraction > 1.0 {
            return Err(invalid(
                "features.leaf_fraction",
                f.leaf_fraction,
                "expected outlier_fraction + leaf_fraction ≤ 1",
            ));
        }
        non_negative("features.leaf_motion_m", f.leaf_motion_m)?;
        if let Some(g) = f.frame_gaps.iter().find(|g| !(1..=1000).contains(*g)) {
            return Err(invalid(
                "features.frame_gaps",
                g,
                "expected gaps of 1 to 1000 frames",
            ));
        }
        Ok(())
    }
}
