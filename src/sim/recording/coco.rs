//! Labelled side-camera frames for detector work, in the COCO object-detection
//! format (cocodataset.org, "Data format"): `DIR/images/side_NNNNNN.jpg` and
//! `DIR/annotations.json`, one category `corn_stalk`, one box per visible stalk
//! (only its visible part, from the renderer's id buffer), `area` the visible
//! pixel count, and the truth stalk id kept as `stalk_id`.
//!
//! Not every visible sliver is a stalk a detector should be asked for: a box
//! whose visible pixels are under [`CROWD_FRACTION`] of the image (1024 px at
//! 640×480: a stalk's foot at the frame's border, a gap between two leaves) is
//! written with `iscrowd = 1`, which COCOeval ignores (neither a hit nor a
//! miss). The rule is kept in `info.crowd_rule`, so every score uses it.
//!
//! Written into a sibling staging folder and moved into place at the end, so a
//! run killed half-way leaves no `DIR` that looks complete and an old one intact.

use std::path::{Path, PathBuf};

use serde::Serialize;

/// Visible pixels, as a fraction of the image, under which a box is `iscrowd`.
pub const CROWD_FRACTION: f64 = 1.0 / 300.0;

/// Whether a box of `pixels` visible pixels in a `width`×`height` image is one
/// no detector should be asked for (see the module's documentation).
pub fn is_crowd(pixels: u32, width: u32, height: u32) -> bool {
    f64::from(pixels) < CROWD_FRACTION * f64::from(width) * f64::from(height)
}

/// One stalk's visible box: [x_min, y_min, x_max, y_max] in pixel edges.
#[derive(Clone, Debug, PartialEq)]
pub struct LabelledBox {
    pub stalk_id: u64,
    pub bbox: [f64; 4],
    pub pixels: u32,
}

#[derive(Serialize)]
struct Image {
    id: u64,
    file_name: String,
    width: u32,
    height: u32,
    /// ROS stamp of the frame (ns), to find it in the bag.
    stamp_ns: u64,
}

#[derive(Serialize)]
struct Annotation {
    id: u64,
    image_id: u64,
    category_id: u32,
    /// [x, y, width, height] (px).
    bbox: [f64; 4],
    area: f64,
    iscrowd: u8,
    stalk_id: u64,
}

/// Streams frames into a COCO folder.
pub struct CocoWriter {
    target: PathBuf,
    staging: PathBuf,
    images: Vec<Image>,
    annotations: Vec<Annotation>,
}

impl CocoWriter {
    /// Starts `dir` (replaced only when [`CocoWriter::finish`] succeeds).
    pub fn create(dir: &Path) -> std::io::Result<CocoWriter> {
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_else(|| "coco".to_string());
        let parent = dir
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent)?;
        let staging = parent.join(format!(".{name}.partial-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&staging);
        std::fs::create_dir_all(staging.join("images"))?;
        Ok(CocoWriter {
            target: dir.to_path_buf(),
            staging,
            images: Vec::new(),
            annotations: Vec::new(),
        })
    }

    /// Adds one side frame (its JPEG bytes) and its boxes.
    pub fn add(
        &mut self,
        stamp_ns: u64,
        width: u32,
        height: u32,
        jpeg: &[u8],
        boxes: &[LabelledBox],
    ) -> std::io::Result<()> {
        let id = self.images.len() as u64 + 1;
        let file_name = format!("images/side_{id:06}.jpg");
        std::fs::write(self.staging.join(&file_name), jpeg)?;
        self.images.push(Image {
            id,
            file_name,
            width,
            height,
            stamp_ns,
        });
        for b in boxes {
            let [x0, y0, x1, y1] = b.bbox;
            self.annotations.push(Annotation {
                id: self.annotations.len() as u64 + 1,
                image_id: id,
                category_id: 1,
                bbox: [x0, y0, x1 - x0, y1 - y0],
                area: f64::from(b.pixels),
                iscrowd: u8::from(is_crowd(b.pixels, width, height)),
                stalk_id: b.stalk_id,
            });
        }
        Ok(())
    }

    /// Writes `annotations.json` and moves the folder into place.
    pub fn finish(self) -> std::io::Result<()> {
        let doc = serde_json::json!({
            "info": {
                "description": "rowslam rendered side-camera frames (simulated corn row)",
                "version": "1",
                "crowd_rule": format!(
                    "iscrowd = 1 when a box's visible pixels are under 1/{:.0} of the image",
                    1.0 / CROWD_FRACTION
                ),
            },
            "licenses": [],
            "images": self.images,
            "annotations": self.annotations,
            "categories": [{"id": 1, "name": "corn_stalk", "supercategory": "plant"}],
        });
        let text = serde_json::to_vec(&doc).map_err(std::io::Error::other)?;
        std::fs::write(self.staging.join("annotations.json"), text)?;
        crate::graph::io::replace_dir(&self.staging, &self.target)
    }
}

impl Drop for CocoWriter {
    fn drop(&mut self) {
        // A writer dropped before `finish` (an error, a panic) leaves nothing.
        let _ = std::fs::remove_dir_all(&self.staging);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slivers_under_a_three_hundredth_of_the_frame_are_crowd() {
        // 640×480 / 300 = 1024 px.
        assert!(is_crowd(1023, 640, 480));
        assert!(!is_crowd(1024, 640, 480));
        // 424×240 / 300 = 339.2 px.
        assert!(is_crowd(339, 424, 240) && !is_crowd(340, 424, 240));
    }
}
