//! From a graph file's records to factors: the one place that knows which factor
//! type each [`Measurement`] becomes and which keys, in which order, it takes.
//!
//! [`factor`] reads a record's keys through [`RecordKeys`], which hands each one
//! out typed (`TypedKey<SE3>` for a pose, `TypedKey<Plane3>` for a plane, ...)
//! after checking its letter, so a record whose keys do not fit its measurement
//! is refused here with a [`RecordError`], not inside a factor.

use nalgebra::Vector3;

use super::graph_file::{FactorRecord, Measurement};
use super::PoseRecord;
use crate::graph::camera::detection_point;
use crate::graph::factors::{
    BetweenSE3, CornLineFactor, GnssFactor, GravityFactor, GroundPlaneFactor, ParallelPlanesFactor,
    PerpendicularPlanesFactor, Pinhole, PlaneDistanceFactor, PointOnPlaneFactor, PriorSE3,
    ScalarPriorFactor, ScaledBetweenSE3, StalkDetectionFactor, WithExtrinsic,
};
use crate::graph::{Camera, Factor, Key, Plane3, TypedKey, Unit3, SE3};

/// Why a record cannot become a factor (the file and record index are added by
/// the caller).
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum RecordError {
    #[error("bad key '{0}'")]
    BadKey(String),
    #[error("keys {keys:?} do not fit: {why}")]
    Keys { keys: Vec<String>, why: String },
    #[error("a number is not finite")]
    NotFinite,
    #[error("{0} is zero or not finite")]
    ZeroVector(&'static str),
    #[error("bad {0}")]
    BadPose(&'static str),
    #[error("camera {index} does not exist ({count} cameras)")]
    NoCamera { index: usize, count: usize },
    #[error("camera '{0}' has a bad body_from_camera")]
    BadMounting(String),
    #[error("camera '{0}' has bad intrinsics")]
    BadIntrinsics(String),
}

/// A record's keys, taken one by one in the order its measurement's doc line
/// lists them.
struct RecordKeys<'a> {
    keys: Vec<Key>,
    next: usize,
    names: &'a [String],
}

impl<'a> RecordKeys<'a> {
    fn new(names: &'a [String]) -> Result<Self, RecordError> {
        let keys = names
            .iter()
            .map(|k| Key::parse(k).ok_or_else(|| RecordError::BadKey(k.clone())))
            .collect::<Result<_, _>>()?;
        Ok(RecordKeys {
            keys,
            next: 0,
            names,
        })
    }

    fn misfit(&self, why: String) -> RecordError {
        RecordError::Keys {
            keys: self.names.to_vec(),
            why,
        }
    }

    /// The next key, which must have one of `letters` (`what` names it).
    fn take(&mut self, letters: &[char], what: &str) -> Result<Key, RecordError> {
        let position = self.next + 1;
        let Some(&key) = self.keys.get(self.next) else {
            return Err(self.misfit(format!("key {position} ({what}) is missing")));
        };
        if !letters.contains(&key.letter()) {
            return Err(self.misfit(format!("key {position} {key} is not {what}")));
        }
        self.next += 1;
        Ok(key)
    }

    fn pose(&mut self) -> Result<TypedKey<SE3>, RecordError> {
        self.take(&['x'], "a pose (x)").map(TypedKey::from_key)
    }

    fn ground(&mut self) -> Result<TypedKey<Plane3>, RecordError> {
        self.take(&['g'], "a ground plane (g)")
            .map(TypedKey::from_key)
    }

    fn corn(&mut self) -> Result<TypedKey<Plane3>, RecordError> {
        self.take(&['p'], "a corn plane (p)")
            .map(TypedKey::from_key)
    }

    fn plane(&mut self) -> Result<TypedKey<Plane3>, RecordError> {
        self.take(&['g', 'p'], "a plane (g or p)")
            .map(TypedKey::from_key)
    }

    fn stalk(&mut self) -> Result<TypedKey<Vector3<f64>>, RecordError> {
        self.take(&['s'], "a stalk (s)").map(TypedKey::from_key)
    }

    fn scalar(&mut self) -> Result<Key, RecordError> {
        self.take(&['k'], "a scalar (k)")
    }

    /// After the last key: nothing may be left over.
    fn end(&self) -> Result<(), RecordError> {
        if self.next == self.keys.len() {
            Ok(())
        } else {
            Err(self.misfit(format!(
                "{} keys where the measurement takes {}",
                self.keys.len(),
                self.next
            )))
        }
    }
}

fn finite(values: &[f64]) -> Result<(), RecordError> {
    if values.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(RecordError::NotFinite)
    }
}

fn unit(v: &[f64; 3], what: &'static str) -> Result<Unit3, RecordError> {
    Unit3::new(Vector3::from(*v)).ok_or(RecordError::ZeroVector(what))
}

/// Camera `index`'s mounting and pinhole model.
fn camera(cameras: &[Camera], index: usize) -> Result<(SE3, Pinhole), RecordError> {
    let camera = cameras.get(index).ok_or(RecordError::NoCamera {
        index,
        count: cameras.len(),
    })?;
    let pose = camera
        .body_from_camera()
        .ok_or_else(|| RecordError::BadMounting(camera.name.clone()))?;
    let k = camera.intrinsics;
    if !k.is_valid() {
        return Err(RecordError::BadIntrinsics(camera.name.clone()));
    }
    Ok((
        pose,
        Pinhole {
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
        },
    ))
}

fn is_camera_measurement(m: &Measurement) -> bool {
    matches!(
        m,
        Measurement::GroundPlane { .. }
            | Measurement::CornLine { .. }
            | Measurement::StalkDetection { .. }
            | Measurement::PlaneDistance { .. }
    )
}

/// A camera's mounting and pinhole model, as the record's factor sees them.
type Mounting<'a> = &'a dyn Fn(usize) -> Result<(SE3, Pinhole), RecordError>;

/// The factor of one record. A camera factor whose second key is an `e` key
/// refines that camera's mounting: it is built with an identity extrinsic (it
/// then sees world_from_camera directly) and wrapped in [`WithExtrinsic`].
pub fn factor(cameras: &[Camera], record: &FactorRecord) -> Result<Box<dyn Factor>, RecordError> {
    let mut keys = RecordKeys::new(&record.keys)?;
    let extrinsic = (is_camera_measurement(&record.measurement)
        && keys.keys.len() > 2
        && keys.keys[1].letter() == 'e')
        .then(|| keys.keys.remove(1));
    let mounting = |index: usize| -> Result<(SE3, Pinhole), RecordError> {
        let (body_from_camera, k) = camera(cameras, index)?;
        let mounting = match extrinsic {
            Some(_) => SE3::identity(),
            None => body_from_camera,
        };
        Ok((mounting, k))
    };
    let keys = &mut keys;
    let factor = match &record.measurement {
        Measurement::Between { relative } => between(keys, relative)?,
        Measurement::ScalarPrior { value } => {
            let k = keys.scalar()?;
            finite(&[*value])?;
            Box::new(ScalarPriorFactor::new(k, *value))
        }
        Measurement::PosePrior { pose } => {
            // A pose's prior, or an extrinsic's (`extrinsic_prior`).
            let x = keys.take(&['x', 'e'], "a pose (x) or an extrinsic (e)")?;
            let pose = pose.to_se3().ok_or(RecordError::BadPose("prior pose"))?;
            Box::new(PriorSE3::new(TypedKey::from_key(x), pose))
        }
        Measurement::GroundPlane { camera, normal, d } => {
            ground_plane(keys, &mounting, *camera, normal, *d)?
        }
        Measurement::CornLine { camera, direction } => {
            let (x, p) = (keys.pose()?, keys.corn()?);
            let (body_from_camera, _) = mounting(*camera)?;
            let v = unit(direction, "direction")?;
            Box::new(CornLineFactor::new(x, p, body_from_camera, v))
        }
        Measurement::StalkDetection {
            camera,
            bbox,
            centre_u,
            ..
        } => stalk_detection(keys, &mounting, *camera, bbox, *centre_u)?,
        Measurement::PointOnPlane => {
            Box::new(PointOnPlaneFactor::new(keys.stalk()?, keys.plane()?))
        }
        Measurement::Perpendicular => {
            Box::new(PerpendicularPlanesFactor::new(keys.plane()?, keys.plane()?))
        }
        Measurement::ParallelPlanes { reference, offset } => {
            let (a, b) = (keys.plane()?, keys.plane()?);
            finite(reference)?;
            finite(&[*offset])?;
            Box::new(ParallelPlanesFactor::new(
                a,
                b,
                Vector3::from(*reference),
                *offset,
            ))
        }
        Measurement::PlaneDistance {
            camera, distance, ..
        } => {
            let (x, p) = (keys.pose()?, keys.corn()?);
            finite(&[*distance])?;
            let (body_from_camera, _) = mounting(*camera)?;
            Box::new(PlaneDistanceFactor::new(x, p, body_from_camera, *distance))
        }
        Measurement::Gnss {
            lever_arm,
            position,
        } => {
            let x = keys.pose()?;
            finite(lever_arm)?;
            finite(position)?;
            Box::new(GnssFactor::new(
                x,
                Vector3::from(*lever_arm),
                Vector3::from(*position),
            ))
        }
        Measurement::Gravity { up } => {
            let x = keys.pose()?;
            Box::new(GravityFactor::new(x, unit(up, "up")?))
        }
    };
    keys.end()?;
    Ok(match extrinsic {
        Some(e) => Box::new(WithExtrinsic::new(factor, e)),
        None => factor,
    })
}

/// Odometry: \[x_from, x_to\], or \[x_from, x_to, k\] with the scale variable.
fn between(keys: &mut RecordKeys, relative: &PoseRecord) -> Result<Box<dyn Factor>, RecordError> {
    let z = relative
        .to_se3()
        .ok_or(RecordError::BadPose("relative pose"))?;
    let (from, to) = (keys.pose()?, keys.pose()?);
    Ok(if keys.keys.len() == 3 {
        Box::new(ScaledBetweenSE3::new(from, to, keys.scalar()?, z))
    } else {
        Box::new(BetweenSE3::new(from, to, z))
    })
}

fn ground_plane(
    keys: &mut RecordKeys,
    mounting: Mounting,
    camera: usize,
    normal: &[f64; 3],
    d: f64,
) -> Result<Box<dyn Factor>, RecordError> {
    let (x, g) = (keys.pose()?, keys.ground()?);
    finite(&[d])?;
    let (body_from_camera, _) = mounting(camera)?;
    let n = unit(normal, "normal")?;
    // n·p + d = 0 with a non-unit n: d scales with it.
    let scale = Vector3::from(*normal).norm();
    Ok(Box::new(GroundPlaneFactor::new(
        x,
        g,
        body_from_camera,
        n,
        d / scale,
    )))
}

fn stalk_detection(
    keys: &mut RecordKeys,
    mounting: Mounting,
    camera: usize,
    bbox: &[f64; 4],
    centre_u: Option<f64>,
) -> Result<Box<dyn Factor>, RecordError> {
    let (x, s, g) = (keys.pose()?, keys.stalk()?, keys.ground()?);
    finite(bbox)?;
    if let Some(u) = centre_u {
        finite(&[u])?;
    }
    let (body_from_camera, k) = mounting(camera)?;
    let centre = detection_point(bbox, centre_u);
    Ok(Box::new(StalkDetectionFactor::new(
        x,
        s,
        g,
        body_from_camera,
        k,
        centre,
    )))
}
