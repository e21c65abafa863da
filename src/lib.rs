//! rowslam: semantic SLAM for corn stalks under the canopy, after ROW-SLAM
//! (Yuan, Hong, Sattar, Isler, ICRA 2022; arXiv 2109.07134), with a factor-graph backend.
//!
//! The data flow, one module per stage (ARCHITECTURE.md draws it):
//!
//! - [`sim`]: a simulated field run ([`sim::simulate`]) and its rendered ROS 2
//!   bag ([`sim::recording::record`]), with the truth beside them.
//! - [`frontend`]: a run's measurements become factor records
//!   ([`frontend::builder::build_factors`]); the paper's estimator
//!   ([`frontend::initializer`]) gives the initial values.
//! - [`graph`]: keys, Lie groups, variables, factors ([`graph::FactorGraph`])
//!   and the file formats ([`graph::io`]: the graph file, g2o, BAL).
//! - [`solvers`]: sparse Gauss-Newton / Levenberg-Marquardt on faer
//!   ([`solvers::optimize`]), Schur complement, covariances.
//! - [`mapping`]: from measurements to a solved map ([`mapping::build_graph`],
//!   then [`mapping::run`] with the `paper` or `joint` configuration) and the
//!   result file.
//! - [`eval`]: the metrics against truth ([`eval::evaluate`]) and the ablation
//!   table ([`eval::ablation`]).
//! - [`export`]: maps out to rerun, CSV, GeoJSON and TUM; [`plots`]: PNG charts.
//! - [`bag`]: reading and writing ROS 2 bags ([`bag::Bag::open`], CDR messages).
//! - [`geo`]: the field's local ENU frame on WGS84; [`run_folder`]: a simulated
//!   run's folder; [`cli`]: the `rowslam` command line.
//!
//! A pose graph from scratch:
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
