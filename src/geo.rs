//! The field's local ENU frame (x east, y north, z up) on the WGS84 ellipsoid:
//! ENU ↔ ECEF ↔ geodetic (latitude, longitude, ellipsoidal height), as in
//! NIMA TR8350.2 ("Department of Defense World Geodetic System 1984", 2000)
//! §4 and the usual ENU rotation (e.g. pymap3d's `enu2ecef`).

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// WGS84 semi-major axis (m) and flattening.
const A: f64 = 6_378_137.0;
const F: f64 = 1.0 / 298.257_223_563;

/// Where the local ENU frame's origin sits on the globe.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GeoOrigin {
    pub latitude_deg: f64,
    pub longitude_deg: f64,
    /// Above the WGS84 ellipsoid (m).
    pub altitude_m: f64,
}

fn e2() -> f64 {
    F * (2.0 - F)
}

/// ECEF (m) of a geodetic position.
pub fn geodetic_to_ecef(lat_deg: f64, lon_deg: f64, h: f64) -> Vector3<f64> {
    let (phi, lam) = (lat_deg.to_radians(), lon_deg.to_radians());
    let n = A / (1.0 - e2() * phi.sin().powi(2)).sqrt();
    Vector3::new(
        (n + h) * phi.cos() * lam.cos(),
        (n + h) * phi.cos() * lam.sin(),
        (n * (1.0 - e2()) + h) * phi.sin(),
    )
}

/// Geodetic (deg, deg, m) of an ECEF position, by fixed-point iteration on the
/// latitude (converges to well below a micrometre within ten steps near the surface).
pub fn ecef_to_geodetic(p: &Vector3<f64>) -> (f64, f64, f64) {
    let lam = p.y.atan2(p.x);
    let r = p.x.hypot(p.y);
    let mut phi = p.z.atan2(r * (1.0 - e2()));
    let mut h = 0.0;
    for _ in 0..20 {
        let n = A / (1.0 - e2() * phi.sin().powi(2)).sqrt();
        h = if phi.cos().abs() > 1e-9 {
            r / phi.cos() - n
        } else {
            p.z.abs() - n * (1.0 - e2())
        };
        let next = p.z.atan2(r * (1.0 - e2() * n / (n + h)));
        let done = (next - phi).abs() < 1e-15;
        phi = next;
        if done {
            break;
        }
    }
    (phi.to_degrees(), lam.to_degrees(), h)
}

impl GeoOrigin {
    /// Rows: the east, north and up unit vectors in ECEF.
    fn enu_axes(&self) -> Matrix3<f64> {
        let (phi, lam) = (
            self.latitude_deg.to_radians(),
            self.longitude_deg.to_radians(),
        );
        let (sp, cp, sl, cl) = (phi.sin(), phi.cos(), lam.sin(), lam.cos());
        Matrix3::new(-sl, cl, 0.0, -sp * cl, -sp * sl, cp, cp * cl, cp * sl, sp)
    }

    /// (latitude°, longitude°, height m) of a local ENU point.
    pub fn to_geodetic(&self, enu: &Vector3<f64>) -> (f64, f64, f64) {
        let o = geodetic_to_ecef(self.latitude_deg, self.longitude_deg, self.altitude_m);
        ecef_to_geodetic(&(o + self.enu_axes().transpose() * enu))
    }

    /// The local ENU point of a geodetic position.
    pub fn to_enu(&self, lat_deg: f64, lon_deg: f64, h: f64) -> Vector3<f64> {
        let o = geodetic_to_ecef(self.latitude_deg, self.longitude_deg, self.altitude_m);
        self.enu_axes() * (geodetic_to_ecef(lat_deg, lon_deg, h) - o)
    }

    /// Parses `LAT,LON,ALT` (degrees, degrees, metres).
    pub fn parse(text: &str) -> Result<GeoOrigin, String> {
        let parts: Vec<f64> = text
            .split(',')
            .map(|p| p.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| format!("'{text}': expected LAT,LON,ALT in degrees and metres"))?;
        match parts[..] {
            [lat, lon, alt]
                if (-90.0..=90.0).contains(&lat)
                    && (-180.0..=180.0).contains(&lon)
                    && alt.is_finite() =>
            {
                Ok(GeoOrigin {
                    latitude_deg: lat,
                    longitude_deg: lon,
                    altitude_m: alt,
                })
            }
            _ => Err(format!(
                "'{text}': expected LAT in [−90, 90], LON in [−180, 180] and a finite ALT"
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_points_and_round_trips() {
        // On the equator at the prime meridian ECEF is (a + h, 0, 0).
        let p = geodetic_to_ecef(0.0, 0.0, 10.0);
        assert!((p - Vector3::new(A + 10.0, 0.0, 0.0)).norm() < 1e-9);
        // The pole: z = b + h.
        let b = A * (1.0 - F);
        assert!((geodetic_to_ecef(90.0, 0.0, 0.0).z - b).abs() < 1e-9);
        // A field in Illinois: ENU → geodetic → ENU within a micrometre, 1 km out.
        let o = GeoOrigin {
            latitude_deg: 40.0648,
            longitude_deg: -88.2089,
            altitude_m: 220.0,
        };
        for enu in [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(300.0, -0.76, 0.2),
            Vector3::new(-1000.0, 1000.0, -5.0),
        ] {
            let (lat, lon, h) = o.to_geodetic(&enu);
            assert!((o.to_enu(lat, lon, h) - enu).norm() < 1e-6);
        }
        // 1 m north is about 1/111 km of latitude there.
        let (lat, lon, _) = o.to_geodetic(&Vector3::new(0.0, 1.0, 0.0));
        assert!(((lat - o.latitude_deg) * 111_030.0 - 1.0).abs() < 0.01);
        assert!((lon - o.longitude_deg).abs() < 1e-12);
        assert!(GeoOrigin::parse("40.1,-88.2,220").is_ok());
        assert!(GeoOrigin::parse("100,0,0").is_err());
        assert!(GeoOrigin::parse("40.1,-88.2").is_err());
    }
}
