//! The geometry-level field simulator: a corn field, a rover driving along a row,
//! and the measurements its sensors would give, with the truth beside them.

pub mod truth;

pub use truth::Truth;
