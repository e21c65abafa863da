//! Charts as PNG, for where people look rather than read: the ablation table as
//! bars (`ablate --plot`), the stalk error along the row (`eval --plot`). Drawn
//! with plotters' bitmap backend; text in DejaVu Sans, shipped in `assets/fonts`
//! so a machine without fonts draws the same picture.

use std::path::Path;
use std::sync::Once;

use plotters::coord::ranged1d::SegmentValue;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

use crate::eval::{Metrics, StalkError};

static FONT: Once = Once::new();

fn font() {
    FONT.call_once(|| {
        // Only fails on a malformed font file, which is compiled in and tested.
        let _ = register_font(
            "sans-serif",
            FontStyle::Normal,
            include_bytes!("../assets/fonts/DejaVuSans.ttf"),
        );
    });
}

#[derive(Debug, thiserror::Error)]
#[error("{path}: cannot draw the chart: {message}")]
pub struct PlotError {
    pub path: std::path::PathBuf,
    pub message: String,
}

fn error(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Draws into a temporary PNG beside `path` and renames it into place, so a
/// failure leaves the user's file as it was.
fn atomically(
    path: &Path,
    draw: impl FnOnce(&Path) -> Result<(), PlotError>,
) -> Result<(), PlotError> {
    crate::graph::io::replace_atomically(path, draw).map_err(|mut e: PlotError| {
        if e.path.as_os_str().is_empty() {
            e.path = path.to_path_buf();
        }
        e
    })
}

impl From<std::io::Error> for PlotError {
    fn from(e: std::io::Error) -> Self {
        PlotError {
            path: std::path::PathBuf::new(),
            message: e.to_string(),
        }
    }
}

/// Colours of successive series.
const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// One horizontal bar chart per metric, one bar per configuration; a failed
/// configuration gets no bar and its reason in place of one.
pub fn ablation_chart(
    rows: &[(String, Result<Metrics, String>)],
    path: &Path,
) -> Result<(), PlotError> {
    font();
    atomically(path, |tmp| draw_ablation(rows, tmp))
}

/// A bar chart panel: its title and the metric it shows.
type Panel = (&'static str, fn(&Metrics) -> f64);

fn draw_ablation(rows: &[(String, Result<Metrics, String>)], path: &Path) -> Result<(), PlotError> {
    let metrics: [Panel; 3] = [
        ("ε1 (cm)", |m| m.eps1_cm),
        ("absolute RMSE (cm)", |m| m.abs_rmse_cm),
        ("ε2 (px)", |m| m.eps2_px),
    ];
    let height = 120 + 34 * rows.len() as u32;
    // Each panel's title says the unit; bars are on a log axis.
    let root = BitMapBackend::new(path, (1500, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| error(path, e))?;
    let panels = root.split_evenly((1, metrics.len()));
    for (p, (panel, (title, value))) in panels.iter().zip(metrics).enumerate() {
        let values: Vec<Option<f64>> = rows
            .iter()
            .map(|(_, m)| m.as_ref().ok().map(value).filter(|v| v.is_finite()))
            .collect();
        // A log axis: one broken configuration is off by orders of magnitude.
        let max = values
            .iter()
            .flatten()
            .fold(0.0f64, |a, &b| a.max(b))
            .max(1e-6)
            * 3.0;
        let min = values
            .iter()
            .flatten()
            .fold(f64::INFINITY, |a, &b| if b > 0.0 { a.min(b) } else { a })
            .min(max / 10.0)
            / 3.0;
        let label_area = if p == 0 { 230 } else { 10 };
        let mut chart = ChartBuilder::on(panel)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(label_area)
            .build_cartesian_2d((min..max).log_scale(), (0..rows.len()).into_segmented())
            .map_err(|e| error(path, e))?;
        let names: Vec<String> = rows.iter().map(|(n, _)| n.clone()).collect();
        chart
            .configure_mesh()
            .disable_y_mesh()
            .x_labels(5)
            .x_label_formatter(&|v| {
                format!("{v:.3}")
                    .trim_end_matches('0')
                    .trim_end_matches('.')
                    .to_string()
            })
            .y_labels(rows.len())
            .y_label_formatter(&|v| match v {
                SegmentValue::CenterOf(i) if p == 0 => names.get(*i).cloned().unwrap_or_default(),
                _ => String::new(),
            })
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(|e| error(path, e))?;
        let color = PALETTE[p % PALETTE.len()];
        chart
            .draw_series(values.iter().enumerate().filter_map(|(i, v)| {
                v.map(|v| {
                    let mut bar = Rectangle::new(
                        [
                            (min, SegmentValue::Exact(i)),
                            (v.max(min), SegmentValue::Exact(i + 1)),
                        ],
                        color.filled(),
                    );
                    bar.set_margin(5, 5, 0, 0);
                    bar
                })
            }))
            .map_err(|e| error(path, e))?;
        chart
            .draw_series(values.iter().enumerate().map(|(i, v)| {
                let text = match (v, &rows[i].1) {
                    (Some(v), _) => format!("{v:.2}"),
                    (None, Err(_)) => "failed".to_string(),
                    (None, Ok(_)) => "–".to_string(),
                };
                Text::new(
                    text,
                    (v.unwrap_or(min).max(min) * 1.08, SegmentValue::CenterOf(i)),
                    ("sans-serif", 14),
                )
            }))
            .map_err(|e| error(path, e))?;
    }
    root.present().map_err(|e| error(path, e))
}

/// Each matched stalk's horizontal error against its position along the row,
/// one series per result, with its claimed 1-σ (horizontal) as a line where the
/// result has covariances.
pub fn stalk_error_chart(
    results: &[(String, Vec<StalkError>)],
    path: &Path,
) -> Result<(), PlotError> {
    font();
    atomically(path, |tmp| draw_stalk_errors(results, tmp))
}

fn draw_stalk_errors(results: &[(String, Vec<StalkError>)], path: &Path) -> Result<(), PlotError> {
    let horizontal = |s: &StalkError| 100.0 * s.error_m[0].hypot(s.error_m[1]);
    let all = results.iter().flat_map(|(_, s)| s.iter());
    let (mut lo, mut hi, mut top) = (f64::INFINITY, f64::NEG_INFINITY, 1e-6f64);
    for s in all {
        lo = lo.min(s.along_m);
        hi = hi.max(s.along_m);
        top = top.max(horizontal(s));
        if let Some(sig) = s.sigma_m {
            top = top.max(100.0 * sig[0].hypot(sig[1]));
        }
    }
    if !lo.is_finite() {
        return Err(error(path, "no matched stalk to plot"));
    }
    let root = BitMapBackend::new(path, (1400, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| error(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption("stalk error along the row", ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d((lo - 0.5)..(hi + 0.5), 0.0..top * 1.1)
        .map_err(|e| error(path, e))?;
    chart
        .configure_mesh()
        .x_desc("position along the row (m)")
        .y_desc("horizontal error (cm)")
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| error(path, e))?;
    for (r, (name, stalks)) in results.iter().enumerate() {
        let color = PALETTE[r % PALETTE.len()];
        chart
            .draw_series(
                stalks
                    .iter()
                    .map(|s| Circle::new((s.along_m, horizontal(s)), 3, color.filled())),
            )
            .map_err(|e| error(path, e))?
            .label(name.clone())
            .legend(move |(x, y)| Circle::new((x, y), 4, color.filled()));
        let sigma: Vec<(f64, f64)> = stalks
            .iter()
            .filter_map(|s| s.sigma_m.map(|v| (s.along_m, 100.0 * v[0].hypot(v[1]))))
            .collect();
        if !sigma.is_empty() {
            chart
                .draw_series(LineSeries::new(sigma, color.stroke_width(1)))
                .map_err(|e| error(path, e))?
                .label(format!("{name}: 1-σ"))
                .legend(move |(x, y)| PathElement::new(vec![(x - 8, y), (x + 8, y)], color));
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(|e| error(path, e))?;
    root.present().map_err(|e| error(path, e))
}
