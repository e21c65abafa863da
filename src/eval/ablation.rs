//! The ablation (`rowslam ablate`, the paper's Table III and more): the paper's
//! estimator, the joint solve, and the joint solve without each factor kind the
//! graph holds, each scored against the run's truth.

use std::collections::BTreeSet;

use super::evaluate;
use super::table::Row;
use crate::graph::io::{GraphFile, GraphSelection};
use crate::graph::FactorKind;
use crate::mapping::{joint_solver_options, run, Config};
use crate::sim::Truth;

/// The ablation: paper, joint, and joint without each kind present in the graph.
pub fn ablation_rows(
    file: &GraphFile,
    name: &str,
    truth: &Truth,
    kernels: &GraphSelection,
) -> Vec<Row> {
    let present: BTreeSet<FactorKind> = file
        .factors
        .iter()
        .filter_map(|r| FactorKind::from_name(&r.kind))
        .collect();
    let mut configs: Vec<(String, Config, GraphSelection)> = vec![
        ("paper".into(), Config::Paper, GraphSelection::default()),
        ("joint".into(), Config::Joint, kernels.clone()),
    ];
    for kind in present {
        let mut s = kernels.clone();
        s.disabled.insert(kind);
        configs.push((format!("joint − {}", kind.name()), Config::Joint, s));
    }
    configs
        .into_iter()
        .map(|(row, config, selection)| {
            let metrics = run(
                file,
                name,
                config,
                &selection,
                &joint_solver_options(),
                false,
            )
            .map_err(|e| e.to_string())
            .and_then(|map| evaluate(&map, file, truth).map_err(|e| e.to_string()));
            Row { name: row, metrics }
        })
        .collect()
}
