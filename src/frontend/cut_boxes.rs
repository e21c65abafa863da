//! Boxes cut by the image border.
//!
//! A side camera sweeps along the row, so every stalk track starts and ends with
//! boxes that the left or right image border cuts (about a fifth of all boxes in
//! the simulated rows). The centre of a cut box is the centre of the visible part,
//! off the stalk's axis by half the hidden width: 14 px at the median on the
//! simulated 300 m rows (4.5σ of a box centre), up to 50. The uncut edge is still where the stalk's silhouette ends, and
//! the track's other boxes say how wide that silhouette is (the stalk stays at one
//! depth while it crosses the image), so the axis is the uncut edge less half the
//! track's median uncut width.

use std::cmp::Ordering;

/// What a stalk detection factor measures for a box cut by the image border.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CutBoxes {
    /// The box centre, as for any box (biased by half the hidden width).
    Centre,
    /// The uncut edge less half the track's median uncut width.
    #[default]
    UncutEdge,
}

/// A box edge within this of the image border (px) counts as cut by it: detectors
/// clamp boxes to [0, width] or to [0, width − 1].
const BORDER_PX: f64 = 1.0;

/// Whether box [u_min, v_min, u_max, v_max] is cut by the (left, right) border of
/// an image `width` px wide.
pub fn cut_sides(b: &[f64; 4], width: f64) -> (bool, bool) {
    (b[0] <= BORDER_PX, b[2] >= width - BORDER_PX)
}

/// For each box [u_min, v_min, u_max, v_max] of one track in an image `width` px
/// wide, with `slants[i]` the du/dv of a stem's image at box i
/// ([`crate::frontend::stem_surface::axis_slant`]; 0 for a level camera): the u of
/// the stalk's axis where the box is cut by the left or right border and
/// narrower than the stalk's silhouette there, else None (the box centre
/// stands). Boxes cut on both sides, and tracks without an uncut box, keep their
/// centres: there is nothing to measure the width by.
///
/// A tilted camera sees a vertical stem slanted toward the vanishing point of
/// the vertical, the more so the farther from the image centre: its silhouette
/// spans the axis's own u-extent |slant|·height plus the stem's width. The
/// track's stem width is its uncut boxes' median width less their axes' extent,
/// and a cut box's axis is its uncut edge less half the silhouette's width there.
/// (Fitting each stalk's lean as a slant of its own as well fitted the edges'
/// jitter more than the lean: ε1 0.60 → 0.64 cm with GNSS.)
/// Without the slant, the width of the boxes at the image centre would stand for
/// that of the slanted ones at the border, and every cut box would sit inward of
/// its axis: with the scale free and no GNSS to hold it, that shrank a simulated
/// row by 3 % more (docs/results/robustness.md).
pub fn uncut_centres(boxes: &[[f64; 4]], slants: &[f64], width: f64) -> Vec<Option<f64>> {
    let cut = |b: &[f64; 4]| cut_sides(b, width);
    // The axis's own u-extent in box i.
    let extent = |i: usize, b: &[f64; 4]| slants.get(i).map_or(0.0, |s| s.abs()) * (b[3] - b[1]);
    let mut stems: Vec<f64> = boxes
        .iter()
        .enumerate()
        .filter(|(_, b)| cut(b) == (false, false))
        .map(|(i, b)| (b[2] - b[0]) - extent(i, b))
        .collect();
    stems.sort_by(|a, b| a.partial_cmp(b).unwrap_or(Ordering::Equal));
    let Some(stem) = stems.get(stems.len() / 2).copied() else {
        return vec![None; boxes.len()];
    };
    boxes
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let full = stem + extent(i, b);
            if b[2] - b[0] >= full {
                return None;
            }
            match cut(b) {
                (true, false) => Some(b[2] - 0.5 * full),
                (false, true) => Some(b[0] + 0.5 * full),
                _ => None,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cut_box_is_centred_from_its_uncut_edge() {
        // A 30 px wide stalk entering at the left border, crossing, leaving at
        // the right (image 640 px wide).
        let boxes = [
            [0.0, 10.0, 12.0, 400.0],    // 18 px hidden on the left
            [100.0, 10.0, 130.0, 400.0], // uncut
            [300.0, 12.0, 331.0, 401.0], // uncut, 31 px
            [500.0, 10.0, 529.0, 400.0], // uncut, 29 px
            [620.0, 10.0, 640.0, 400.0], // 10 px hidden on the right
            [0.0, 0.0, 640.0, 480.0],    // cut on both sides
        ];
        let centres = uncut_centres(&boxes, &[], 640.0);
        assert_eq!(centres[0], Some(12.0 - 15.0));
        assert_eq!(centres[1..4], [None, None, None]);
        assert_eq!(centres[4], Some(620.0 + 15.0));
        assert_eq!(centres[5], None);
    }

    #[test]
    fn clamped_to_the_last_pixel_counts_as_cut_and_wide_cut_boxes_stand() {
        let boxes = [
            [300.0, 0.0, 330.0, 1.0],
            [610.0, 0.0, 639.0, 1.0], // clamped to width − 1, 29 px: cut
            [0.5, 0.0, 40.0, 1.0],    // cut, but wider than the track: kept
        ];
        let centres = uncut_centres(&boxes, &[], 640.0);
        assert_eq!(centres, vec![None, Some(625.0), None]);
    }

    /// A stem 20 px wide whose image slants by 0.1 px per row (0.2 at the right
    /// border): a 100 px tall box at the centre is 30 px wide, an uncut one at the
    /// border would be 40. The box cut at the right border keeps its left edge,
    /// and its axis is 20 px right of it, not the 15 the central width says.
    #[test]
    fn a_slanted_stem_is_centred_from_its_uncut_edge_by_its_own_width() {
        let boxes = [
            [300.0, 100.0, 330.0, 200.0], // uncut, slant 0.1
            [400.0, 100.0, 432.0, 200.0], // uncut, slant 0.12
            [610.0, 100.0, 640.0, 200.0], // cut on the right, slant 0.2
        ];
        let centres = uncut_centres(&boxes, &[0.1, 0.12, -0.2], 640.0);
        assert_eq!(centres[..2], [None, None]);
        assert!((centres[2].unwrap() - (610.0 + 20.0)).abs() < 1e-9);
    }

    #[test]
    fn a_track_without_uncut_boxes_keeps_its_centres() {
        let boxes = [[0.0, 0.0, 10.0, 1.0], [630.0, 0.0, 640.0, 1.0]];
        assert_eq!(uncut_centres(&boxes, &[], 640.0), vec![None, None]);
        assert!(uncut_centres(&[], &[], 640.0).is_empty());
    }
}
