//! The solve's chart for point landmarks: each point stored in a host pose's frame.
//!
//! Along a long row the weakest direction of the problem is the whole trajectory
//! bending between the headland fixes with every stalk carried along. In world
//! coordinates that step moves poses and stalks by metres whose huge curvatures
//! cancel to a remainder a million times smaller, and the Gauss-Newton model of
//! the remainder is poor, so LM crawls. Stored in the frame of the keyframe in the
//! middle of its track, a stalk rides along with the trajectory and the step only
//! bends the pose chain (see [`crate::graph::factors::AnchoredPoints`]). The
//! optimum is the same point: only the coordinates LM steps in change.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

use crate::graph::factors::AnchoredPoints;
use crate::graph::{FactorGraph, Key, Value, Values};

/// Which pose each anchored point is stored under.
#[derive(Clone, Debug, Default)]
pub struct Anchoring {
    host_of: BTreeMap<Key, Key>,
}

impl Anchoring {
    /// A host for every free Point3 that shares a factor with an SE3 pose: the
    /// middle one, in key order, of the poses it shares factors with (for a stalk,
    /// the keyframe halfway along its track, which keeps the lever arms short).
    pub fn choose(graph: &FactorGraph, values: &Values, fixed: &BTreeSet<Key>) -> Self {
        let is_pose = |k: &Key| matches!(values.value(*k), Some(Value::SE3(_)));
        let is_free_point =
            |k: &Key| !fixed.contains(k) && matches!(values.value(*k), Some(Value::Point3(_)));
        let mut poses_of: BTreeMap<Key, BTreeSet<Key>> = BTreeMap::new();
        for entry in graph.entries() {
            let keys = entry.factor.keys();
            for point in keys.iter().filter(|k| is_free_point(k)) {
                poses_of
                    .entry(*point)
                    .or_default()
                    .extend(keys.iter().filter(|k| is_pose(k)));
            }
        }
        let host_of = poses_of
            .into_iter()
            .filter_map(|(point, poses)| {
                let middle = poses.len() / 2;
                poses.into_iter().nth(middle).map(|host| (point, host))
            })
            .collect();
        Anchoring { host_of }
    }

    pub fn is_empty(&self) -> bool {
        self.host_of.is_empty()
    }

    /// The pose `point` is stored under.
    pub fn host_of(&self, point: Key) -> Option<Key> {
        self.host_of.get(&point).copied()
    }

    /// The graph with every factor on an anchored point wrapped to take the point
    /// in its host's frame (the factors are shared, not copied).
    pub fn graph(&self, graph: &FactorGraph, values: &Values) -> FactorGraph {
        let mut out = FactorGraph::new();
        for entry in graph.entries() {
            let keys = entry.factor.keys();
            let hosts: Vec<(Key, Key)> = keys
                .iter()
                .filter_map(|k| self.host_of(*k).map(|h| (*k, h)))
                .collect();
            let factor = if hosts.is_empty() {
                Arc::clone(&entry.factor)
            } else {
                let dims: Vec<usize> = keys
                    .iter()
                    .map(|k| values.value(*k).map_or(0, Value::dim))
                    .collect();
                Arc::new(AnchoredPoints::new(
                    Arc::clone(&entry.factor),
                    &dims,
                    &hosts,
                ))
            };
            out.add_shared(factor, entry.noise.clone(), entry.kernel, entry.kind);
        }
        out
    }

    /// World points → host-frame points (other values as they are).
    pub fn to_local(&self, values: &Values) -> Values {
        self.convert(values, |h, p| {
            h.rotation.matrix().transpose() * (p - h.translation)
        })
    }

    /// Host-frame points → world points (other values as they are).
    pub fn to_world(&self, values: &Values) -> Values {
        self.convert(values, |h, q| h.rotation.matrix() * q + h.translation)
    }

    fn convert(
        &self,
        values: &Values,
        map: impl Fn(&crate::graph::SE3, &nalgebra::Vector3<f64>) -> nalgebra::Vector3<f64>,
    ) -> Values {
        let mut out = values.clone();
        for (&point, &host) in &self.host_of {
            if let (Some(Value::Point3(p)), Some(Value::SE3(h))) =
                (values.value(point), values.value(host))
            {
                out.insert_value(point, Value::Point3(map(h, p)));
            }
        }
        out
    }
}
