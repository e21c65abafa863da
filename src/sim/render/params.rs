//! `RenderParams`: every parameter of the image renderer, the `[render]` section
//! of a scenario file.
//!
//! Units are in the names (`_m` metres, `_deg` degrees, `_px` pixels); fractions and
//! probabilities lie in [0, 1]; colours are linear RGB in [0, 1]. The defaults are
//! the conventional look; [`RenderParams::for_preset`] gives the others.

use serde::{Deserialize, Serialize};

use crate::sim::SimError;

/// Every rendering parameter (one TOML section, `[render]`).
///
/// ```
/// use rowslam::sim::render::RenderParams;
/// let organic = RenderParams::for_preset("organic");
/// assert!(organic.weeds.ground_per_m2 > RenderParams::default().weeds.ground_per_m2);
/// assert!(organic.validate().is_ok());
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderParams {
    /// Corn growth stage V5..=V12 (the number of leaves with a visible collar):
    /// sets leaf count, leaf length and canopy closure. Default 8 (mid-season; the
    /// paper's fields span V5–V12).
    pub growth_stage: u32,
    /// Visual-only rows beyond each of the two rows the rover drives between, at
    /// ±1.5, ±2.5, … row spacings from the centre line (not in the truth or the id
    /// buffer). Default 2 per side.
    pub background_rows: u32,
    /// Plants farther than this from the camera are not drawn; fog hides the cut
    /// (m). Default 10 m.
    pub max_distance_m: f64,
    pub leaves: LeafLook,
    pub weeds: WeedLook,
    pub soil: SoilLook,
    pub light: LightParams,
    pub depth: DepthParams,
}

/// `[render.leaves]`: corn leaves (curved ribbons attached at the stalk nodes).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeafLook {
    /// Multiplies the stage's leaf length (≈0.30 m at V5 to ≈0.83 m at V12, the
    /// longest mid-canopy leaf). Default 1.
    pub length_scale: f64,
    /// Leaf width as a fraction of its length. Default 0.1 (corn leaves are about
    /// 8–10 cm wide at 80 cm).
    pub width_ratio: f64,
    /// How far leaves arch over and droop (1 = typical; 0 = straight). Default 1.
    pub droop: f64,
    /// Flutter amplitude of each leaf about its collar in the wind (deg), at the
    /// scene's wind period and 2.3× faster. Default 0 (calm); windy 8°.
    pub sway_deg: f64,
    /// Colour variation between leaves (fraction). Default 0.12.
    pub colour_variation: f64,
    /// Plants farther than this from the camera use a third of the leaf segments (m).
    /// Default 2.5 m.
    pub lod_distance_m: f64,
}

/// `[render.weeds]`: the look of weeds: the scene's weed stems, and visual-only
/// ground weeds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WeedLook {
    /// Visual-only ground weeds per square metre of field (uniform over the rows
    /// drawn). Default 2 (herbicide-treated); organic 30.
    pub ground_per_m2: f64,
    /// Fractions of the ground weeds that are broadleaf rosettes and grass tufts;
    /// the rest are small upright stems with leaves. Default 0.45, 0.35.
    pub rosette_fraction: f64,
    pub grass_fraction: f64,
    /// Multiplies the size of the ground weeds. Default 1 (rosettes ≈10–25 cm
    /// across).
    pub size_scale: f64,
    /// Leaf pairs on each of the scene's weed stems. Default 3.
    pub stem_leaf_pairs: u32,
}

/// `[render.soil]`: the ground's relief and texture (a world-anchored tile, so
/// ground features are static between frames).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SoilLook {
    /// Peak small-scale relief added to the scene's ground (m). Default 0.003.
    pub relief_m: f64,
    /// Residue pieces (straw, stalk fragments) per square metre. Default 150.
    pub residue_per_m2: f64,
    /// Stones per square metre. Default 60.
    pub stones_per_m2: f64,
    /// Mean linear albedo of the bare soil. Default [0.30, 0.20, 0.12] (brown loam).
    pub colour: [f64; 3],
}

/// `[render.light]`: sky, sun flecks through the canopy, shade and haze.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightParams {
    /// Sun direction (deg above the horizon; deg from +x toward +y). Default 55°,
    /// 200°.
    pub sun_elevation_deg: f64,
    pub sun_azimuth_deg: f64,
    /// Fraction of the ground lit by sun flecks under a closed canopy. Default 0.3.
    pub fleck_fraction: f64,
    /// Typical size of a sun fleck (m). Default 0.06.
    pub fleck_size_m: f64,
    /// How much darker the air below a closed canopy is (fraction of the light
    /// removed at the ground at V12). Default 0.55.
    pub canopy_darkening: f64,
    /// Multiplies every pixel's linear radiance (camera exposure). Default 1.
    pub exposure: f64,
    /// Linear colour of the sky at the zenith and of the haze at distance.
    /// Default [0.62, 0.74, 0.90] and [0.30, 0.36, 0.30].
    pub sky_colour: [f64; 3],
    pub haze_colour: [f64; 3],
    /// Distance at which haze covers 63 % of a surface (m). Default 9 m.
    pub haze_distance_m: f64,
}

/// `[render.depth]`: the aligned depth image, with RealSense D435-like noise.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthParams {
    /// false: the true depth rounded to mm, holes only outside [min, max] depth
    /// and where nothing was hit. Default true.
    pub noise: bool,
    /// Stereo baseline (m) and subpixel disparity error: σ_z = z²·subpixel /
    /// (fx·baseline) (Intel, "Depth RMS error", D400 datasheet and the RealSense
    /// tuning white paper). Default 0.05 m (D435), 0.08 px.
    pub baseline_m: f64,
    pub subpixel: f64,
    /// Depth range (m): nearer or farther is a hole (0). Default 0.2 m (D435 Min-Z
    /// at 640×480; 0.28 m at 1280×720, datasheet) and 10 m.
    pub min_depth_m: f64,
    pub max_depth_m: f64,
    /// A depth jump larger than this fraction of the depth is an edge. Default 0.04.
    pub edge_threshold: f64,
    /// Pixels on the far side within this distance of an edge are holes with
    /// `edge_hole_probability` (stereo occlusion and window straddling). Default 2
    /// px, 0.8.
    pub edge_hole_px: u32,
    pub edge_hole_probability: f64,
    /// Probability that a 3×3 px block of a thin surface (leaf, weed) is a hole.
    /// Default 0.15.
    pub thin_hole_probability: f64,
    /// Probability of a random single-pixel dropout. Default 0.003.
    pub dropout_probability: f64,
}

impl Default for RenderParams {
    /// The conventional look.
    fn default() -> Self {
        RenderParams {
            growth_stage: 8,
            background_rows: 2,
            max_distance_m: 10.0,
            leaves: LeafLook {
                length_scale: 1.0,
                width_ratio: 0.1,
                droop: 1.0,
                sway_deg: 0.0,
                colour_variation: 0.12,
                lod_distance_m: 2.5,
            },
            weeds: WeedLook {
                ground_per_m2: 2.0,
                rosette_fraction: 0.45,
                grass_fraction: 0.35,
                size_scale: 1.0,
                stem_leaf_pairs: 3,
            },
            soil: SoilLook {
                relief_m: 0.003,
                residue_per_m2: 150.0,
                stones_per_m2: 60.0,
                colour: [0.30, 0.20, 0.12],
            },
            light: LightParams {
                sun_elevation_deg: 55.0,
                sun_azimuth_deg: 200.0,
                fleck_fraction: 0.3,
                fleck_size_m: 0.06,
                canopy_darkening: 0.55,
                exposure: 1.0,
                sky_colour: [0.62, 0.74, 0.90],
                haze_colour: [0.30, 0.36, 0.30],
                haze_distance_m: 9.0,
            },
            depth: DepthParams {
                noise: true,
                baseline_m: 0.05,
                subpixel: 0.08,
                min_depth_m: 0.2,
                max_depth_m: 10.0,
                edge_threshold: 0.04,
                edge_hole_px: 2,
                edge_hole_probability: 0.8,
                thin_hole_probability: 0.15,
                dropout_probability: 0.003,
            },
        }
    }
}

// The scenario's range checks, with the section's prefix on every key.
fn invalid(key: &str, value: impl std::fmt::Display, expected: &str) -> SimError {
    crate::sim::validate::invalid(&format!("render.{key}"), value, expected)
}

fn in_range(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), SimError> {
    crate::sim::validate::within(&format!("render.{key}"), v, lo, hi)
}

/// A count in 0..=max.
fn at_most(key: &str, v: u32, max: u32) -> Result<(), SimError> {
    if v <= max {
        Ok(())
    } else {
        Err(invalid(key, v, &format!("expected 0..={max}")))
    }
}

fn positive(key: &str, v: f64) -> Result<(), SimError> {
    crate::sim::validate::positive(&format!("render.{key}"), v)
}

fn colour(key: &str, c: &[f64; 3]) -> Result<(), SimError> {
    for (v, axis) in c.iter().zip(["[0]", "[1]", "[2]"]) {
        in_range(&format!("{key}{axis}"), *v, 0.0, 1.0)?;
    }
    Ok(())
}

impl RenderParams {
    /// The look of a scenario preset: `organic` heavy weeds, `windy` fluttering
    /// leaves, `consistent` no weeds; anything else the conventional look.
    pub fn for_preset(preset: &str) -> RenderParams {
        let mut p = RenderParams::default();
        match preset {
            "organic" => {
                p.weeds.ground_per_m2 = 30.0;
                p.weeds.stem_leaf_pairs = 4;
                p.soil.residue_per_m2 = 80.0;
            }
            "windy" => p.leaves.sway_deg = 8.0,
            "consistent" => p.weeds.ground_per_m2 = 0.0,
            _ => {}
        }
        p
    }

    /// Checks every range; the error names the first bad field (`render.…`).
    pub fn validate(&self) -> Result<(), SimError> {
        if !(5..=12).contains(&self.growth_stage) {
            return Err(invalid(
                "growth_stage",
                self.growth_stage,
                "expected a V-stage in 5..=12",
            ));
        }
        at_most("background_rows", self.background_rows, 8)?;
        in_range("max_distance_m", self.max_distance_m, 0.5, 100.0)?;
        let l = &self.leaves;
        in_range("leaves.length_scale", l.length_scale, 0.1, 3.0)?;
        in_range("leaves.width_ratio", l.width_ratio, 0.01, 0.5)?;
        in_range("leaves.droop", l.droop, 0.0, 2.0)?;
        in_range("leaves.sway_deg", l.sway_deg, 0.0, 45.0)?;
        in_range("leaves.colour_variation", l.colour_variation, 0.0, 1.0)?;
        in_range("leaves.lod_distance_m", l.lod_distance_m, 0.0, 100.0)?;
        let w = &self.weeds;
        in_range("weeds.ground_per_m2", w.ground_per_m2, 0.0, 500.0)?;
        in_range("weeds.rosette_fraction", w.rosette_fraction, 0.0, 1.0)?;
        in_range("weeds.grass_fraction", w.grass_fraction, 0.0, 1.0)?;
        if w.rosette_fraction + w.grass_fraction > 1.0 {
            return Err(invalid(
                "weeds.grass_fraction",
                w.grass_fraction,
                "expected rosette_fraction + grass_fraction ≤ 1",
            ));
        }
        in_range("weeds.size_scale", w.size_scale, 0.1, 5.0)?;
        at_most("weeds.stem_leaf_pairs", w.stem_leaf_pairs, 16)?;
        let s = &self.soil;
        in_range("soil.relief_m", s.relief_m, 0.0, 0.02)?;
        in_range("soil.residue_per_m2", s.residue_per_m2, 0.0, 2000.0)?;
        in_range("soil.stones_per_m2", s.stones_per_m2, 0.0, 2000.0)?;
        colour("soil.colour", &s.colour)?;
        let g = &self.light;
        in_range("light.sun_elevation_deg", g.sun_elevation_deg, 5.0, 90.0)?;
        in_range("light.sun_azimuth_deg", g.sun_azimuth_deg, -360.0, 360.0)?;
        in_range("light.fleck_fraction", g.fleck_fraction, 0.0, 1.0)?;
        in_range("light.fleck_size_m", g.fleck_size_m, 0.005, 1.0)?;
        in_range("light.canopy_darkening", g.canopy_darkening, 0.0, 1.0)?;
        in_range("light.exposure", g.exposure, 0.01, 100.0)?;
        colour("light.sky_colour", &g.sky_colour)?;
        colour("light.haze_colour", &g.haze_colour)?;
        positive("light.haze_distance_m", g.haze_distance_m)?;
        let d = &self.depth;
        in_range("depth.baseline_m", d.baseline_m, 0.001, 1.0)?;
        in_range("depth.subpixel", d.subpixel, 0.0, 2.0)?;
        in_range("depth.min_depth_m", d.min_depth_m, 0.0, 10.0)?;
        in_range("depth.max_depth_m", d.max_depth_m, 0.1, 65.0)?;
        if d.max_depth_m <= d.min_depth_m {
            return Err(invalid(
                "depth.max_depth_m",
                d.max_depth_m,
                "expected more than depth.min_depth_m",
            ));
        }
        in_range("depth.edge_threshold", d.edge_threshold, 0.0, 1.0)?;
        at_most("depth.edge_hole_px", d.edge_hole_px, 16)?;
        in_range(
            "depth.edge_hole_probability",
            d.edge_hole_probability,
            0.0,
            1.0,
        )?;
        in_range(
            "depth.thin_hole_probability",
            d.thin_hole_probability,
            0.0,
            1.0,
        )?;
        in_range("depth.dropout_probability", d.dropout_probability, 0.0, 1.0)?;
        Ok(())
    }

    /// Canopy closure over the rover's row in [0, 1]: 0 at V5, 1 at V12.
    pub(super) fn canopy_closure(&self) -> f64 {
        let v = f64::from(self.growth_stage.clamp(5, 12));
        ((v - 5.0) / 7.0).powf(1.2)
    }
}

#[cfg(test)]
#[allow(clippy::field_reassign_with_default)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate_and_a_bad_field_is_named() {
        for preset in ["conventional", "organic", "windy", "consistent"] {
            RenderParams::for_preset(preset).validate().unwrap();
        }
        let mut p = RenderParams::default();
        p.growth_stage = 13;
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("render.growth_stage"), "{e}");
        let mut p = RenderParams::default();
        p.depth.min_depth_m = f64::NAN;
        assert!(p
            .validate()
            .unwrap_err()
            .to_string()
            .contains("depth.min_depth_m"));
    }

    #[test]
    fn params_round_trip_through_toml_and_reject_unknown_keys() {
        let p = RenderParams::for_preset("windy");
        let text = toml::to_string(&p).unwrap();
        let back: RenderParams = toml::from_str(&text).unwrap();
        assert_eq!(back, p);
        let bad = text.replace("growth_stage", "growth_stag");
        assert!(toml::from_str::<RenderParams>(&bad).is_err());
    }
}
