//! The geometry-level field simulator: a corn field, a rover driving along a row,
//! and the measurements its sensors would give, with the truth beside them.
//!
//! - [`scenario`]: every parameter, with units and the source of each default;
//!   [`presets`] names four of them; [`scenario_file`] reads, writes and edits them as
//!   TOML; [`validate`] checks their ranges.
//! - [`scene`]: the field (ground, rows, stalks, weeds, wind).
//! - [`rover`]: the true trajectory.
//! - `sensors`: the measurements (odometry, planes, detections, matches, GNSS).
//! - [`truth`]: what really was there (`RUN/truth.json`).
//!
//! Everything is generated about the world origin, then every world-frame quantity
//! (truth stalks and trajectory, the first-pose prior, GNSS) is shifted by
//! `run.offset`; camera- and body-frame measurements do not depend on it. The same
//! scenario and seed give bit-identical output.
//!
//! ```
//! use rowslam::sim::{simulate, Scenario};
//!
//! let mut scenario = Scenario::preset("conventional").unwrap();
//! scenario.set("run.length_m=3").unwrap();
//! let run = simulate(&scenario, 7).unwrap();
//! assert_eq!(run.truth.trajectory.len(), run.measurements.keyframe_stamps.len());
//! assert_eq!(run.truth.detection_stalks.len(), run.measurements.detections.len());
//! ```

pub mod error;
pub mod presets;
pub mod random;
pub mod realism;
pub mod recording;
pub mod render;
pub mod rover;
pub mod scenario;
pub mod scenario_file;
pub mod scene;
pub(crate) mod sensors;
pub mod truth;
pub mod validate;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

pub use error::SimError;
pub use scenario::Scenario;
pub use scene::Scene;
pub use truth::{TrueDetection, TrueFrame, Truth};

use crate::frontend::observations::Measurements;
use crate::graph::io::PoseRecord;
use truth::{GeoOrigin, TrueStalk, TRUTH_FORMAT, TRUTH_VERSION};

/// A simulated run: its resolved scenario, the measurements and the truth.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimulatedRun {
    pub scenario: Scenario,
    pub measurements: Measurements,
    pub truth: Truth,
}

/// Simulates `scenario` with `seed`; the scenario is validated first.
pub fn simulate(scenario: &Scenario, seed: u64) -> Result<SimulatedRun, SimError> {
    scenario.validate()?;
    let scene = Scene::build(scenario, seed)?;
    let trajectory = rover::drive(scenario, &scene, seed)?;
    let sensed = sensors::measure(scenario, &scene, &trajectory, seed)?;
    let f = &scenario.field;
    let mut truth = Truth {
        format: TRUTH_FORMAT.to_string(),
        version: TRUTH_VERSION,
        origin: GeoOrigin {
            latitude_deg: f.latitude_deg,
            longitude_deg: f.longitude_deg,
            altitude_m: f.altitude_m,
        },
        row_spacing_m: f.row_spacing_m,
        stalks: scene
            .stalks
            .iter()
            .map(|s| TrueStalk {
                id: s.id,
                row: s.row,
                ground_point: s.stem.ground_point,
                diameter_m: s.stem.diameter_m,
                height_m: s.stem.height_m,
                lean_rad: s.lean_rad,
                lean_azimuth_rad: s.lean_azimuth_rad,
            })
            .collect(),
        trajectory: trajectory
            .world_from_body
            .iter()
            .map(PoseRecord::from)
            .collect(),
        detection_stalks: sensed.detection_stalks,
        detection_keyframes: sensed
            .measurements
            .detections
            .iter()
            .map(|d| d.keyframe)
            .collect(),
        seed: Some(seed),
        odometry_scale_error: None,
        frames: Vec::new(),
        side_detections: Vec::new(),
        seen_stalks: None,
    };
    truth.odometry_scale_error =
        Truth::odometry_scale_error_of(&sensed.measurements.odometry, &truth.trajectory);
    let mut measurements = sensed.measurements;
    let offset = Vector3::from(scenario.run.offset);
    shift(&mut truth, &mut measurements, offset);
    Ok(SimulatedRun {
        scenario: scenario.clone(),
        measurements,
        truth,
    })
}

/// Adds `offset` to every world-frame position (a left translation of the world).
fn shift(truth: &mut Truth, measurements: &mut Measurements, offset: Vector3<f64>) {
    let add = |t: &mut [f64; 3]| {
        for (v, o) in t.iter_mut().zip(offset.iter()) {
            *v += o;
        }
    };
    for stalk in &mut truth.stalks {
        stalk.ground_point += offset;
    }
    for pose in &mut truth.trajectory {
        add(&mut pose.translation);
    }
    add(&mut measurements.first_pose.world_from_body.translation);
    for fix in &mut measurements.gnss {
        fix.position += offset;
    }
}
