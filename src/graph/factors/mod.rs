//! The factor kinds. Each struct holds its measurement only.

pub mod between;
pub mod prior;

pub use between::{BetweenFactor, BetweenSE2, BetweenSE3};
pub use prior::{PriorFactor, PriorSE2, PriorSE3};
