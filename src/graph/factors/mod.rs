//! The factor kinds. Each struct holds its measurement only.

pub mod between;
pub mod extrinsic;
pub mod frames;
pub mod gnss;
pub mod gravity;
pub mod plane_observations;
pub mod plane_relations;
pub mod prior;
pub mod reprojection;
pub mod scaled_odometry;
pub mod stalk_detection;

pub use between::{BetweenFactor, BetweenSE2, BetweenSE3};
pub use extrinsic::WithExtrinsic;
pub use gnss::GnssFactor;
pub use gravity::GravityFactor;
pub use plane_observations::{CornLineFactor, GroundPlaneFactor, PlaneDistanceFactor};
pub use plane_relations::{ParallelPlanesFactor, PerpendicularPlanesFactor, PointOnPlaneFactor};
pub use prior::{PriorFactor, PriorSE2, PriorSE3};
pub use reprojection::SnavelyReprojectionFactor;
pub use scaled_odometry::{ScalarPriorFactor, ScaledBetweenSE3};
pub use stalk_detection::{Pinhole, StalkDetectionFactor};
