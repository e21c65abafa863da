//! Bundle-adjustment problems in the BAL text format (Agarwal et al., "Bundle
//! Adjustment in the Large", ECCV 2010; format on the BAL project page):
//!
//! ```text
//! <cameras> <points> <observations>
//! <camera> <point> <x> <y>            one line per observation
//! <9 numbers per camera>              angle-axis R (3), t (3), f, k1, k2
//! <3 numbers per point>
//! ```
//!
//! Camera i becomes key `c{i}`, point j key `l{j}`; each observation is a
//! [`SnavelyReprojectionFactor`] with unit noise, so the cost is ½·Σ‖r‖² in
//! pixels², the convention of Ceres and of ../shared/bench.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::TextFileError;

use nalgebra::{Vector2, Vector3};

use crate::graph::factors::SnavelyReprojectionFactor;
use crate::graph::{
    FactorGraph, FactorKind, Key, NoiseModel, Point3, SnavelyCamera, TypedKey, Value, Values, SE3,
    SO3,
};

/// Why a BAL file could not be used: the file, and the line.
pub type BalError = TextFileError;

/// One pixel measurement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BalObservation {
    pub camera: usize,
    pub point: usize,
    pub pixel: Vector2<f64>,
}

/// A BAL problem as read.
///
/// ```
/// use rowslam::graph::io::bal::BalProblem;
///
/// // One camera at the origin looking down −z, one point 2 m in front.
/// let text = "1 1 1\n0 0 10.0 0.0\n0 0 0  0 0 0  100 0 0\n-0.2 0 -2\n";
/// let problem = BalProblem::parse("tiny.txt".as_ref(), text).unwrap();
/// // Predicted pixel: f·(−x/z) = 100·(−0.1) = −10; observed 10: cost ½·20².
/// let cost = problem.graph().cost(&problem.values()).unwrap();
/// assert!((cost - 200.0).abs() < 1e-9);
/// let bad = BalProblem::parse("bad.txt".as_ref(), "1 1 1\n0 3 1 1\n").unwrap_err();
/// assert!(bad.to_string().starts_with("bad.txt:2:"), "{bad}");
/// ```
#[derive(Clone, Debug)]
pub struct BalProblem {
    pub path: PathBuf,
    pub cameras: Vec<SnavelyCamera>,
    pub points: Vec<Point3>,
    pub observations: Vec<BalObservation>,
}

/// Key of camera i.
pub const fn camera_key(i: usize) -> TypedKey<SnavelyCamera> {
    TypedKey::new('c', i as u64)
}

/// Key of point j.
pub const fn point_key(j: usize) -> TypedKey<Point3> {
    TypedKey::new('l', j as u64)
}

/// Whitespace-separated numbers with the line each came from.
struct Tokens<'a> {
    path: &'a Path,
    lines: std::iter::Enumerate<std::str::Lines<'a>>,
    current: std::str::SplitWhitespace<'a>,
    line: usize,
}

impl<'a> Tokens<'a> {
    fn new(path: &'a Path, text: &'a str) -> Self {
        Tokens {
            path,
            lines: text.lines().enumerate(),
            current: "".split_whitespace(),
            line: 0,
        }
    }

    fn error(&self, message: String) -> BalError {
        TextFileError::parse(self.path, self.line.max(1), message)
    }

    fn next_token(&mut self, what: &str) -> Result<&'a str, BalError> {
        loop {
            if let Some(t) = self.current.next() {
                return Ok(t);
            }
            match self.lines.next() {
                Some((i, l)) => {
                    self.line = i + 1;
                    self.current = l.split_whitespace();
                }
                None => {
                    return Err(self.error(format!("file ends where {what} was expected")));
                }
            }
        }
    }

    fn number(&mut self, what: &str) -> Result<f64, BalError> {
        let t = self.next_token(what)?;
        match t.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.error(format!("{what}: '{t}' is not a finite number"))),
        }
    }

    fn index(&mut self, what: &str, limit: usize) -> Result<usize, BalError> {
        let t = self.next_token(what)?;
        match t.parse::<usize>() {
            Ok(v) if v < limit => Ok(v),
            Ok(v) => Err(self.error(format!("{what} {v} is out of range (there are {limit})"))),
            Err(_) => Err(self.error(format!("{what}: '{t}' is not a non-negative integer"))),
        }
    }

    fn count(&mut self, what: &str) -> Result<usize, BalError> {
        self.index(what, usize::MAX)
    }
}

impl BalProblem {
    pub fn read(path: &Path) -> Result<Self, BalError> {
        let text = TextFileError::read(path)?;
        Self::parse(path, &text)
    }

    pub fn parse(path: &Path, text: &str) -> Result<Self, BalError> {
        let mut t = Tokens::new(path, text);
        let nc = t.count("the camera count")?;
        let np = t.count("the point count")?;
        let no = t.count("the observation count")?;
        if nc == 0 || np == 0 || no == 0 {
            return Err(
                t.error("the header must give at least one camera, point and observation".into())
            );
        }
        // No allocation beyond what the file can hold (n tokens take at least
        // 2n − 1 bytes): a count larger than that fails where its data ends.
        let room = (text.len() + 1) / 2;
        let mut observations = Vec::with_capacity(no.min(room / 4));
        for _ in 0..no {
            let camera = t.index("camera index", nc)?;
            let point = t.index("point index", np)?;
            let x = t.number("observation x")?;
            let y = t.number("observation y")?;
            observations.push(BalObservation {
                camera,
                point,
                pixel: Vector2::new(x, y),
            });
        }
        let mut cameras = Vec::with_capacity(nc.min(room / 9));
        for _ in 0..nc {
            let mut c = [0.0; 9];
            for v in &mut c {
                *v = t.number("camera parameter")?;
            }
            cameras.push(SnavelyCamera {
                camera_from_world: SE3::new(
                    SO3::exp(&Vector3::new(c[0], c[1], c[2])),
                    Vector3::new(c[3], c[4], c[5]),
                ),
                focal: c[6],
                k1: c[7],
                k2: c[8],
            });
        }
        let mut points = Vec::with_capacity(np.min(room / 3));
        for _ in 0..np {
            let x = t.number("point coordinate")?;
            let y = t.number("point coordinate")?;
            let z = t.number("point coordinate")?;
            points.push(Vector3::new(x, y, z));
        }
        if let Ok(extra) = t.next_token("") {
            return Err(t.error(format!(
                "unexpected '{extra}' after the last point ({np} points were declared)"
            )));
        }
        Ok(BalProblem {
            path: path.to_path_buf(),
            cameras,
            points,
            observations,
        })
    }

    /// One reprojection factor per observation, unit noise, no kernel.
    pub fn graph(&self) -> FactorGraph {
        let mut graph = FactorGraph::new();
        let noise = NoiseModel::unit(2);
        for o in &self.observations {
            graph.add(
                SnavelyReprojectionFactor::new(
                    camera_key(o.camera).key(),
                    point_key(o.point).key(),
                    o.pixel,
                ),
                noise.clone(),
                None,
                FactorKind::Reprojection,
            );
        }
        graph
    }

    /// The file's cameras and points.
    pub fn values(&self) -> Values {
        let mut v = Values::new();
        for (i, c) in self.cameras.iter().enumerate() {
            v.insert(camera_key(i), *c);
        }
        for (j, p) in self.points.iter().enumerate() {
            v.insert(point_key(j), *p);
        }
        v
    }

    /// The problem in BAL format with the cameras and points of `values` (those
    /// missing there keep the file's).
    pub fn to_bal_string(&self, values: &Values) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} {} {}",
            self.cameras.len(),
            self.points.len(),
            self.observations.len()
        );
        for o in &self.observations {
            let _ = writeln!(
                s,
                "{} {} {:.6e} {:.6e}",
                o.camera, o.point, o.pixel.x, o.pixel.y
            );
        }
        for (i, c) in self.cameras.iter().enumerate() {
            let c = match values.value(camera_key(i).key()) {
                Some(Value::SnavelyCamera(v)) => v,
                _ => c,
            };
            let w = c.camera_from_world.rotation.log();
            let t = c.camera_from_world.translation;
            for v in [w.x, w.y, w.z, t.x, t.y, t.z, c.focal, c.k1, c.k2] {
                let _ = writeln!(s, "{v:.16e}");
            }
        }
        for (j, p) in self.points.iter().enumerate() {
            let p = match values.value(point_key(j).key()) {
                Some(Value::Point3(v)) => v,
                _ => p,
            };
            for v in [p.x, p.y, p.z] {
                let _ = writeln!(s, "{v:.16e}");
            }
        }
        s
    }

    /// The key of camera i or point j, for messages.
    pub fn describe(key: Key) -> String {
        match key.letter() {
            'c' => format!("camera {}", key.index()),
            'l' => format!("point {}", key.index()),
            _ => key.to_string(),
        }
    }
}
