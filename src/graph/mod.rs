//! The factor graph. Entry point: [`FactorGraph`], factors ([`Factor`]) with
//! their noise models and kernels, over [`Values`] keyed by typed keys
//! ([`key`]). Beside it the Lie groups, variables, the factor kinds
//! ([`factors`]) and the file formats ([`io`]). Knows nothing of faer.

pub mod camera;
pub mod factor;
pub mod factor_graph;
pub mod factors;
pub mod io;
pub mod key;
pub mod lie;
pub mod noise;
pub mod plane3;
pub mod robust;
pub mod snavely;
pub mod unit3;
pub mod values;
pub mod variable;

/// Numerical-derivative helpers for tests of factors (here and downstream).
#[allow(clippy::expect_used, clippy::panic)]
pub mod testing;

pub use camera::{Camera, Intrinsics};
pub use factor::{Factor, FactorError, FactorKind};
pub use factor_graph::{FactorEntry, FactorGraph, GraphError, Whitened};
pub use key::{Key, TypedKey};
pub use lie::{SE2, SE3, SO3};
pub use noise::NoiseModel;
pub use plane3::Plane3;
pub use robust::RobustKernel;
pub use snavely::SnavelyCamera;
pub use unit3::Unit3;
pub use values::Values;
pub use variable::{Point3, Value, Variable};
