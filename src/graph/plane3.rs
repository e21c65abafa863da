//! Plane3: a plane n·x + d = 0, with its offset kept relative to an anchor point.
//!
//! The plane stores the unit normal n and the signed distance of a fixed anchor
//! point a from the plane, d_a = n·a + d, so d = d_a − n·a. The anchor is chosen at
//! creation near the data (e.g. the first stalk or keyframe) and never moves; a
//! rotation of n then pivots the plane about a nearby point, so a plane 500 m from the
//! origin is as well conditioned as one through it (GTSAM's OrientedPlane3 pivots
//! about the origin and loses precision far out).
//!
//! Tangent (δn₁, δn₂, δd): p ⊕ δ = (n ⊕ δn, d_a + δd), with n ⊕ δn as in [`Unit3`].

use nalgebra::{Vector2, Vector3};

use super::Unit3;

/// An oriented plane with an anchor point.
///
/// ```
/// use nalgebra::Vector3;
/// use rowslam::graph::{Plane3, Unit3};
///
/// // A corn plane y = 0.38 seen 500 m along the row.
/// let normal = Unit3::new(Vector3::y()).unwrap();
/// let plane = Plane3::through_point(normal, Vector3::new(500.0, 0.38, 0.0));
/// assert!((plane.distance(&Vector3::new(501.0, 0.40, 0.2)) - 0.02).abs() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane3 {
    normal: Unit3,
    anchor: Vector3<f64>,
    anchor_distance: f64,
}

impl Plane3 {
    /// The plane n·x + d = 0 anchored at `anchor`.
    pub fn new(normal: Unit3, d: f64, anchor: Vector3<f64>) -> Self {
        let anchor_distance = normal.vector().dot(&anchor) + d;
        Plane3 {
            normal,
            anchor,
            anchor_distance,
        }
    }

    /// The plane whose anchor point lies `anchor_distance` from it along n.
    pub fn from_anchor(normal: Unit3, anchor: Vector3<f64>, anchor_distance: f64) -> Self {
        Plane3 {
            normal,
            anchor,
            anchor_distance,
        }
    }

    /// The plane with normal n through point `on_plane`, anchored there.
    pub fn through_point(normal: Unit3, on_plane: Vector3<f64>) -> Self {
        Plane3 {
            normal,
            anchor: on_plane,
            anchor_distance: 0.0,
        }
    }

    pub fn normal(&self) -> &Unit3 {
        &self.normal
    }
    pub fn anchor(&self) -> &Vector3<f64> {
        &self.anchor
    }
    /// Signed distance of the anchor from the plane.
    pub fn anchor_distance(&self) -> f64 {
        self.anchor_distance
    }
    /// d of n·x + d = 0 (computed; loses precision far from the origin by nature).
    pub fn d(&self) -> f64 {
        self.anchor_distance - self.normal.vector().dot(&self.anchor)
    }

    /// Signed distance n·x + d of a point, evaluated about the anchor.
    pub fn distance(&self, x: &Vector3<f64>) -> f64 {
        self.normal.vector().dot(&(x - self.anchor)) + self.anchor_distance
    }

    pub fn retract(&self, delta: &Vector3<f64>) -> Self {
        Plane3 {
            normal: self.normal.retract(&Vector2::new(delta.x, delta.y)),
            anchor: self.anchor,
            anchor_distance: self.anchor_distance + delta.z,
        }
    }

    /// Inverse of `retract` for a plane with the same anchor.
    pub fn local(&self, other: &Plane3) -> Vector3<f64> {
        // Re-express `other` about this plane's anchor if they differ.
        let other_d = other.distance(&self.anchor);
        let dn = self.normal.local(&other.normal);
        Vector3::new(dn.x, dn.y, other_d - self.anchor_distance)
    }
}
