//! How sharply the row bends, and the plane segment that follows it.
//!
//! A plane segment of length L on a row of radius R departs from the row by its
//! sagitta L²/(8R): the stalks at its middle and ends sit off one flat corn
//! plane by that much, which the plane factors then read as scatter. So the
//! segment length is chosen where the sagitta stays within a tolerance,
//! L = √(8·tol·R), capped by the longest segment asked for; a row whose bend the
//! data cannot tell from noise keeps the longest.
//!
//! The row's heading is the body's (along the odometry chain) plus the row's
//! direction in the body frame, which the front camera's corn line measures:
//! the rover steers about the row, so its own heading wiggles by far more than
//! the row bends. The curvature is the median over the run of the heading's
//! least-squares slope against path length in windows of [`WINDOW_M`], which
//! averages out the corn lines' noise (straight rows read ≈ 0.0015 /m, a row
//! bending at 53 m radius ≈ 0.013 /m and gets 1.6 m segments).

use nalgebra::Vector3;

use crate::graph::lie::se2::wrap_angle;
use crate::graph::SE3;

/// The path length over which the heading's slope is fitted (m).
pub const WINDOW_M: f64 = 4.0;

/// The largest sagitta a segment may have (m): on simulated rows bending at
/// 53 m radius, 1.5 m segments (sagitta 0.5 cm) left a third of the absolute
/// error that 2.5 m ones (1.5 cm) did over that of straight rows.
pub const SAGITTA_TOLERANCE_M: f64 = 0.004;

/// Rows that bend less than this (1/m) are straight as far as the corn lines can
/// tell: their heading's slope over a window scatters by ≈ 0.0015 /m on straight
/// rows, so the row keeps the longest segment.
pub const STRAIGHT_BELOW: f64 = 0.004;

/// The shortest segment the bend may ask for (m): shorter ones hold too few
/// stalks to place a plane.
pub const SHORTEST_SEGMENT_M: f64 = 1.0;

/// The row's heading (rad, unwrapped) and path length (m) at each keyframe that
/// has a corn line: `row_in_body[i]` is keyframe i's row direction in the body
/// frame, if seen.
pub fn row_headings(poses: &[SE3], row_in_body: &[Option<Vector3<f64>>]) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    let mut length = 0.0;
    for (i, x) in poses.iter().enumerate() {
        if i > 0 {
            length += (x.translation - poses[i - 1].translation).norm();
        }
        let Some(d) = row_in_body.get(i).copied().flatten() else {
            continue;
        };
        let w = x.rotation.act(&d);
        if !(w.x.hypot(w.y) > 1e-9) {
            continue;
        }
        let mut heading = w.y.atan2(w.x);
        if let Some(&(_, last)) = out.last() {
            // Unwrap: the heading changes by far less than π between keyframes.
            heading = last + wrap_angle(heading - last);
        }
        out.push((length, heading));
    }
    out
}

/// How many standard errors of a window's slope its median must reach to be a
/// bend: noisier corn lines (a real front camera's scatter 2–4° frame to frame,
/// twice the simulator's) must not read as a bending row.
pub const BEND_SIGNIFICANCE: f64 = 3.0;

/// The row's curvature (1/m): the median |slope| of heading against path length
/// over windows of [`WINDOW_M`], or 0 where that is under [`BEND_SIGNIFICANCE`]
/// times the slopes' median standard error (the corn lines' own noise); `None`
/// when the run is shorter than a window.
pub fn curvature(headings: &[(f64, f64)]) -> Option<f64> {
    let mut slopes = Vec::new();
    let mut errors = Vec::new();
    let mut end = 0;
    for start in 0..headings.len() {
        while end < headings.len() && headings[end].0 < headings[start].0 + WINDOW_M {
            end += 1;
        }
        if end == headings.len() {
            break;
        }
        let window = &headings[start..=end];
        let n = window.len() as f64;
        let (ms, mh) = window
            .iter()
            .fold((0.0, 0.0), |(a, b), (s, h)| (a + s / n, b + h / n));
        let (sxy, sxx) = window.iter().fold((0.0, 0.0), |(a, b), (s, h)| {
            (a + (s - ms) * (h - mh), b + (s - ms) * (s - ms))
        });
        if sxx > 0.0 {
            let slope = sxy / sxx;
            slopes.push(slope.abs());
            if window.len() > 2 {
                let residual2: f64 = window
                    .iter()
                    .map(|(s, h)| (h - mh - slope * (s - ms)).powi(2))
                    .sum();
                errors.push((residual2 / (n - 2.0) / sxx).sqrt());
            }
        }
    }
    if slopes.is_empty() {
        return None;
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let bend = median(slopes);
    let noise = if errors.is_empty() {
        0.0
    } else {
        median(errors)
    };
    Some(if bend >= BEND_SIGNIFICANCE * noise {
        bend
    } else {
        0.0
    })
}

/// The segment length for a row of `curvature` (1/m): √(8·tol/κ), within
/// [[`SHORTEST_SEGMENT_M`], `longest`]; `longest` for a straight row.
pub fn segment_length(curvature: f64, longest: f64) -> f64 {
    if !(curvature >= STRAIGHT_BELOW) {
        return longest;
    }
    (8.0 * SAGITTA_TOLERANCE_M / curvature)
        .sqrt()
        .clamp(SHORTEST_SEGMENT_M.min(longest), longest)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::SO3;

    /// A rover driving an arc of radius R, its heading wiggling about the row by
    /// a steering oscillation that the corn line (the row in the body frame)
    /// cancels: the curvature comes back as 1/R.
    #[test]
    fn an_arc_of_radius_r_reads_one_over_r_despite_steering() {
        let (radius, step) = (60.0, 0.05);
        let mut poses = Vec::new();
        let mut rows = Vec::new();
        for i in 0..600 {
            let s = i as f64 * step;
            let along = s / radius;
            let wiggle = 0.05 * (s * 2.0).sin();
            let position = Vector3::new(radius * along.sin(), radius * (1.0 - along.cos()), 0.0);
            poses.push(SE3::new(
                SO3::exp(&Vector3::new(0.0, 0.0, along + wiggle)),
                position,
            ));
            rows.push(Some(Vector3::new((-wiggle).cos(), (-wiggle).sin(), 0.0)));
        }
        let k = curvature(&row_headings(&poses, &rows)).unwrap();
        assert!((k * radius - 1.0).abs() < 0.01, "κ·R = {}", k * radius);
        let l = segment_length(k, 5.0);
        assert!(
            (l - (8.0 * SAGITTA_TOLERANCE_M * radius).sqrt()).abs() < 0.05,
            "{l}"
        );
        assert_eq!(segment_length(0.0, 5.0), 5.0);
        assert_eq!(segment_length(1e-6, 5.0), 5.0);
        assert_eq!(segment_length(0.9 * STRAIGHT_BELOW, 5.0), 5.0);
        assert_eq!(segment_length(10.0, 5.0), SHORTEST_SEGMENT_M);
    }

    #[test]
    fn a_straight_row_seen_by_noisy_corn_lines_reads_straight() {
        // Corn lines with 0.04 rad of (deterministic, zero-mean) scatter.
        let mut poses = Vec::new();
        let mut rows = Vec::new();
        for i in 0..600 {
            poses.push(SE3::new(
                SO3::identity(),
                Vector3::new(0.05 * i as f64, 0.0, 0.0),
            ));
            let e = 0.04 * 1.7 * ((i * 7919 % 101) as f64 / 50.0 - 1.0);
            rows.push(Some(Vector3::new(e.cos(), e.sin(), 0.0)));
        }
        assert_eq!(curvature(&row_headings(&poses, &rows)), Some(0.0));
    }

    #[test]
    fn a_run_shorter_than_a_window_has_no_curvature() {
        let poses: Vec<SE3> = (0..10)
            .map(|i| SE3::new(SO3::identity(), Vector3::new(0.1 * i as f64, 0.0, 0.0)))
            .collect();
        let rows = vec![Some(Vector3::x()); 10];
        assert_eq!(curvature(&row_headings(&poses, &rows)), None);
    }
}
