//! The variable types a graph can hold, and the [`Value`] enum that stores them.
//!
//! Each type is a manifold with a retraction x ⊕ δ and its inverse `local`
//! (right perturbation for the Lie groups: x ⊕ δ = x·Exp(δ)).

use nalgebra::{DVector, Vector2, Vector3, Vector6};

use super::{Plane3, SnavelyCamera, Unit3, SE2, SE3};

/// A point in 3-D (metres).
pub type Point3 = Vector3<f64>;

/// A variable stored in [`super::Values`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    SE2(SE2),
    SE3(SE3),
    Point3(Point3),
    Unit3(Unit3),
    Plane3(Plane3),
    /// A bundle-adjustment camera (pose, focal length, radial distortion).
    SnavelyCamera(SnavelyCamera),
    /// A plain number (e.g. the odometry's scale error), additive.
    Scalar(f64),
}

impl Value {
    /// Tangent-space dimension.
    pub fn dim(&self) -> usize {
        match self {
            Value::SE2(_) => 3,
            Value::SE3(_) => 6,
            Value::Point3(_) => 3,
            Value::Unit3(_) => 2,
            Value::Plane3(_) => 3,
            Value::SnavelyCamera(_) => 9,
            Value::Scalar(_) => 1,
        }
    }

    pub fn type_name(&self) -> &'static str {
        match self {
            Value::SE2(_) => "SE2",
            Value::SE3(_) => "SE3",
            Value::Point3(_) => "Point3",
            Value::Unit3(_) => "Unit3",
            Value::Plane3(_) => "Plane3",
            Value::SnavelyCamera(_) => "SnavelyCamera",
            Value::Scalar(_) => "Scalar",
        }
    }

    /// x ⊕ δ; `delta` has `self.dim()` entries.
    pub fn retract(&self, delta: &[f64]) -> Value {
        match self {
            Value::SE2(x) => Value::SE2(x.compose(&SE2::exp(&Vector3::from_column_slice(delta)))),
            Value::SE3(x) => Value::SE3(x.compose(&SE3::exp(&Vector6::from_column_slice(delta)))),
            Value::Point3(p) => Value::Point3(p + Vector3::from_column_slice(delta)),
            Value::Unit3(u) => Value::Unit3(u.retract(&Vector2::from_column_slice(delta))),
            Value::Plane3(p) => Value::Plane3(p.retract(&Vector3::from_column_slice(delta))),
            Value::SnavelyCamera(c) => Value::SnavelyCamera(c.retract(delta)),
            Value::Scalar(v) => Value::Scalar(v + delta[0]),
        }
    }

    /// The δ with self ⊕ δ = other; `None` if the types differ.
    pub fn local(&self, other: &Value) -> Option<DVector<f64>> {
        Some(match (self, other) {
            (Value::SE2(a), Value::SE2(b)) => {
                DVector::from_column_slice(a.between(b).log().as_slice())
            }
            (Value::SE3(a), Value::SE3(b)) => {
                DVector::from_column_slice(a.between(b).log().as_slice())
            }
            (Value::Point3(a), Value::Point3(b)) => DVector::from_column_slice((b - a).as_slice()),
            (Value::Unit3(a), Value::Unit3(b)) => DVector::from_column_slice(a.local(b).as_slice()),
            (Value::Plane3(a), Value::Plane3(b)) => {
                DVector::from_column_slice(a.local(b).as_slice())
            }
            (Value::SnavelyCamera(a), Value::SnavelyCamera(b)) => {
                DVector::from_column_slice(&a.local(b))
            }
            (Value::Scalar(a), Value::Scalar(b)) => DVector::from_element(1, b - a),
            _ => return None,
        })
    }

    /// True when every number in the value is finite.
    pub fn is_finite(&self) -> bool {
        match self {
            Value::SE2(x) => x.theta().is_finite() && x.translation.iter().all(|v| v.is_finite()),
            Value::SE3(x) => {
                x.rotation.matrix().iter().all(|v| v.is_finite())
                    && x.translation.iter().all(|v| v.is_finite())
            }
            Value::Point3(p) => p.iter().all(|v| v.is_finite()),
            Value::Unit3(u) => u.vector().iter().all(|v| v.is_finite()),
            Value::Plane3(p) => {
                p.normal().vector().iter().all(|v| v.is_finite())
                    && p.anchor_distance().is_finite()
                    && p.anchor().iter().all(|v| v.is_finite())
            }
            Value::SnavelyCamera(c) => c.is_finite(),
            Value::Scalar(v) => v.is_finite(),
        }
    }
}

/// A type that can be stored in [`super::Values`] under a [`super::TypedKey`].
pub trait Variable: Sized {
    const TYPE_NAME: &'static str;
    fn into_value(self) -> Value;
    fn from_value(value: &Value) -> Option<&Self>;
}

macro_rules! variable {
    ($t:ty, $variant:ident) => {
        impl Variable for $t {
            const TYPE_NAME: &'static str = stringify!($variant);
            fn into_value(self) -> Value {
                Value::$variant(self)
            }
            fn from_value(value: &Value) -> Option<&Self> {
                match value {
                    Value::$variant(v) => Some(v),
                    _ => None,
                }
            }
        }
    };
}

variable!(SE2, SE2);
variable!(SE3, SE3);
variable!(Point3, Point3);
variable!(Unit3, Unit3);
variable!(Plane3, Plane3);
variable!(SnavelyCamera, SnavelyCamera);
variable!(f64, Scalar);
