//! Metrics as tables: one row per configuration (`eval`, `ablate`), as
//! markdown for people and CSV for scripts.

use super::Metrics;

/// One row of an ablation table.
pub struct Row {
    pub name: String,
    pub metrics: Result<Metrics, String>,
}

const COLUMNS: [&str; 12] = [
    "eps1_cm",
    "eps2_px",
    "eps2_u_px",
    "abs_mean_cm",
    "abs_rmse_cm",
    "recall",
    "precision",
    "duplicates",
    "count_error",
    "ate_m",
    "solve_seconds",
    "eps1_pairs",
];

fn cells(m: &Metrics) -> [String; 12] {
    let f = |v: f64, d: usize| {
        if v.is_finite() {
            format!("{v:.d$}")
        } else {
            "–".into()
        }
    };
    [
        f(m.eps1_cm, 2),
        f(m.eps2_px, 2),
        f(m.eps2_u_px, 2),
        f(m.abs_mean_cm, 2),
        f(m.abs_rmse_cm, 2),
        f(m.recall, 3),
        f(m.precision, 3),
        f(m.duplicates, 3),
        f(m.count_error, 3),
        f(m.ate_m, 3),
        f(m.solve_seconds, 3),
        m.eps1_pairs.to_string(),
    ]
}

/// The rows as a markdown table, one column per metric.
pub fn markdown(rows: &[Row]) -> String {
    let mut out = format!(
        "| configuration | {} |\n|---|{}\n",
        COLUMNS.join(" | "),
        "---:|".repeat(COLUMNS.len())
    );
    for r in rows {
        match &r.metrics {
            Ok(m) => out += &format!("| {} | {} |\n", r.name, cells(m).join(" | ")),
            Err(e) => out += &format!("| {} | failed: {} |\n", r.name, e.replace('|', "/")),
        }
    }
    out
}

/// The rows as CSV, with an `error` column for a row that failed.
pub fn csv(rows: &[Row]) -> String {
    let mut out = format!("configuration,{},error\n", COLUMNS.join(","));
    for r in rows {
        match &r.metrics {
            Ok(m) => out += &format!("{},{},\n", r.name, cells(m).join(",").replace('–', "")),
            Err(e) => {
                out += &format!(
                    "{},{}\"{}\"\n",
                    r.name,
                    ",".repeat(COLUMNS.len()),
                    e.replace('"', "'")
                )
            }
        }
    }
    out
}
