//! rowslam: semantic SLAM for corn stalks under the canopy.
//!
//! - [`graph`]: keys, Lie groups, variables, factors, noise models and file formats.
//! - [`solvers`]: sparse Gauss-Newton / Levenberg-Marquardt on faer.
//!
//! ```
//! use rowslam::graph::{factors::{BetweenSE2, PriorSE2}, key::x2, FactorGraph, FactorKind, NoiseModel, Values, SE2};
//! use rowslam::solvers::{optimize, SolverOptions};
//!
//! let mut graph = FactorGraph::new();
//! let noise = NoiseModel::isotropic(3, 0.1).unwrap();
//! graph.add(PriorSE2::new(x2(0), SE2::identity()), noise.clone(), None, FactorKind::PosePrior);
//! graph.add(BetweenSE2::new(x2(0), x2(1), SE2::new(1.0, 0.0, 0.1)), noise, None, FactorKind::Odometry);
//! let mut initial = Values::new();
//! initial.insert(x2(0), SE2::new(0.1, -0.2, 0.05));
//! initial.insert(x2(1), SE2::new(0.8, 0.3, 0.0));
//! let solution = optimize(&graph, &initial, &Default::default(), &SolverOptions::default()).unwrap();
//! assert!(solution.report.final_cost < 1e-12);
//! assert!((solution.values.get(x2(1)).unwrap().translation.x - 1.0).abs() < 1e-6);
//! ```

pub mod bag;
pub mod eval;
pub mod export;
pub mod frontend;
pub mod geo;
pub mod graph;
pub mod mapping;
pub mod plots;
pub mod run_folder;
pub mod sim;
pub mod solvers;

pub mod cli;
