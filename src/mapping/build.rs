//! From a run's measurements to a graph file ready to solve: the frontend's
//! factors ([`builder::build_factors`]), the pose-graph start (a solve of the
//! motion factors alone, on the solving side), then the initial values.

use nalgebra::Vector3;

use crate::frontend::builder::{self, BuildError, BuildReport, BuilderOptions};
use crate::frontend::initializer;
use crate::frontend::observations::{GnssFix, Measurements};
use crate::graph::io::{GraphFile, GraphSelection};
use crate::graph::key::X;
use crate::graph::{FactorKind, Value, Values, SE3};
use crate::solvers::{optimize, SolverOptions};

/// The graph file of `m`: every factor, and the paper's estimate as initial
/// values, made from the pose-graph start when `options.pose_graph_start` and
/// the run has GNSS fixes, else from the odometry chain.
pub fn build_graph(
    m: &Measurements,
    options: &BuilderOptions,
) -> Result<(GraphFile, BuildReport), BuildError> {
    let factors = builder::build_factors(m, options)?;
    let start = if options.pose_graph_start {
        pose_graph_start(&factors.file, &factors.chain, &m.gnss)?
    } else {
        None
    };
    factors.with_initial_values(start.as_ref(), options)
}

/// The trajectory the motion factors alone give: odometry (and its scale
/// variable), the first-pose prior, GNSS and gravity, solved by LM from the odometry
/// chain moved onto the fixes ([`initializer::align_to_gnss`], which removes the
/// chain's gross scale and heading error so the solve starts in the right basin).
/// A long row drifts by metres before its far headland's fixes; starting the
/// joint solve from this instead of the raw chain spares it that long-range
/// correction. `None` without GNSS fixes (nothing to add to the chain).
pub fn pose_graph_start(
    file: &GraphFile,
    chain: &[SE3],
    gnss: &[GnssFix],
) -> Result<Option<Values>, BuildError> {
    if gnss.is_empty() {
        return Ok(None);
    }
    let motion = [
        FactorKind::Odometry,
        FactorKind::PosePrior,
        FactorKind::Gnss,
        FactorKind::Gravity,
        FactorKind::OdometryScale,
    ];
    let selection = GraphSelection {
        disabled: FactorKind::ALL
            .into_iter()
            .filter(|k| !motion.contains(k))
            .collect(),
        kernels: Vec::new(),
    };
    let graph = file
        .to_graph(&selection)
        .map_err(|e| BuildError::Graph(e.to_string()))?;
    let fixes: Vec<(usize, Vector3<f64>)> = gnss.iter().map(|f| (f.keyframe, f.position)).collect();
    let guess = initializer::align_to_gnss(chain, &fixes, 5.0).unwrap_or_else(|| chain.to_vec());
    let mut initial = Values::new();
    for (i, pose) in guess.iter().enumerate() {
        initial.insert_value(X(i as u64).key(), Value::SE3(*pose));
    }
    if let Ok(values) = file.values() {
        for (k, v) in values.iter().filter(|(k, _)| k.letter() == 'k') {
            initial.insert_value(k, *v);
        }
    }
    let solution = optimize(
        &graph,
        &initial,
        &std::collections::BTreeSet::new(),
        &SolverOptions::default(),
    )
    .map_err(|e| BuildError::Graph(format!("the pose-graph start: {e}")))?;
    Ok(Some(solution.values))
}
