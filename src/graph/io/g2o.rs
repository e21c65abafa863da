//! g2o pose-graph files: `VERTEX_SE2`/`EDGE_SE2`, `VERTEX_SE3:QUAT`/`EDGE_SE3:QUAT`
//! and `FIX`.
//!
//! Conventions follow `gtsam.readG2o`: vertex `i` becomes key `x{i}`; an edge's
//! measurement z gives the residual Log(z⁻¹·xᵢ⁻¹·xⱼ); its information matrix is used
//! as it is. g2o lists the SE(3) information in [t, q] order, which is permuted
//! to the (ω, ρ) order of our tangent space. Edges (i, i+1) are `odometry`, the
//! others `loop_closure`.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, Vector3};

use super::TextFileError;
use crate::graph::factors::{BetweenSE2, BetweenSE3};
use crate::graph::key::{x2, X};
use crate::graph::{FactorGraph, FactorKind, Key, NoiseModel, Value, Values, SE2, SE3, SO3};

/// What went wrong reading or writing a g2o file.
#[derive(Debug, thiserror::Error)]
pub enum G2oError {
    #[error(transparent)]
    File(#[from] TextFileError),
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
}

/// 2-D or 3-D pose graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dimension {
    Two,
    Three,
}

/// A relative-pose measurement between two vertices.
#[derive(Clone, Debug)]
pub struct G2oEdge {
    pub from: u64,
    pub to: u64,
    /// `Value::SE2` or `Value::SE3`.
    pub measured: Value,
    /// In our tangent order: (ρx, ρy, θ) in 2-D, (ω, ρ) in 3-D.
    pub information: DMatrix<f64>,
    /// Line in the file, for messages.
    pub line: usize,
}

/// A g2o file as read.
///
/// ```
/// use rowslam::graph::io::g2o::G2oProblem;
///
/// let text = "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1.1 0 0\nEDGE_SE2 0 1 1 0 0 100 0 0 100 0 400\n";
/// let problem = G2oProblem::parse("example.g2o".as_ref(), text).unwrap();
/// let cost = problem.graph().unwrap().cost(&problem.file_values()).unwrap();
/// assert!((cost - 0.5 * 100.0 * 0.1 * 0.1).abs() < 1e-12);
/// let bad = G2oProblem::parse("bad.g2o".as_ref(), "EDGE_SE2 0 1 1 0\n").unwrap_err();
/// assert!(bad.to_string().starts_with("bad.g2o:1:"));
/// ```
#[derive(Clone, Debug)]
pub struct G2oProblem {
    pub path: PathBuf,
    pub dimension: Dimension,
    /// The VERTEX lines (empty for edge-only files such as CSAIL and manhattan).
    pub vertices: BTreeMap<u64, Value>,
    pub edges: Vec<G2oEdge>,
    /// Vertices named on FIX lines.
    pub fixed: BTreeSet<u64>,
}

/// The key of vertex `id`.
pub fn vertex_key(id: u64) -> Key {
    Key::new('x', id)
}

struct Line<'a> {
    path: &'a Path,
    number: usize,
    tokens: Vec<&'a str>,
}

impl Line<'_> {
    fn err(&self, message: impl Into<String>) -> G2oError {
        G2oError::File(TextFileError::parse(self.path, self.number, message.into()))
    }
    fn expect_len(&self, n: usize, what: &str) -> Result<(), G2oError> {
        if self.tokens.len() != n {
            return Err(self.err(format!(
                "{} expects {} fields ({what}), found {}",
                self.tokens[0],
                n - 1,
                self.tokens.len() - 1
            )));
        }
        Ok(())
    }
    fn id(&self, i: usize) -> Result<u64, G2oError> {
        match self.tokens[i].parse::<u64>() {
            Ok(id) if id <= crate::graph::key::MAX_INDEX => Ok(id),
            Ok(id) => Err(self.err(format!(
                "field {i} of {}: vertex id {id} is above the largest supported, {}",
                self.tokens[0],
                crate::graph::key::MAX_INDEX
            ))),
            Err(_) => Err(self.err(format!(
                "field {i} of {}: expected a vertex id, found '{}'",
                self.tokens[0], self.tokens[i]
            ))),
        }
    }
    fn float(&self, i: usize) -> Result<f64, G2oError> {
        let v = self.tokens[i].parse::<f64>().map_err(|_| {
            self.err(format!(
                "field {i} of {}: expected a number, found '{}'",
                self.tokens[0], self.tokens[i]
            ))
        })?;
        if !v.is_finite() {
            return Err(self.err(format!(
                "field {i} of {}: '{}' is not finite",
                self.tokens[0], self.tokens[i]
            )));
        }
        Ok(v)
    }
    fn floats(&self, from: usize, n: usize) -> Result<Vec<f64>, G2oError> {
        (from..from + n).map(|i| self.float(i)).collect()
    }
}

/// The symmetric n×n matrix whose upper triangle is listed row by row.
fn upper_triangular(values: &[f64], n: usize) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(n, n);
    let mut k = 0;
    for r in 0..n {
        for c in r..n {
            m[(r, c)] = values[k];
            m[(c, r)] = values[k];
            k += 1;
        }
    }
    m
}

/// g2o's [t, q] order to our [ω, ρ].
const SE3_PERMUTATION: [usize; 6] = [3, 4, 5, 0, 1, 2];

fn permute(m: &DMatrix<f64>, p: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(p.len(), p.len(), |r, c| m[(p[r], p[c])])
}

fn quaternion(line: &Line, q: &[f64]) -> Result<SO3, G2oError> {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if !(n > 1e-9) {
        return Err(line.err("quaternion has zero norm"));
    }
    if !n.is_finite() {
        return Err(line.err("quaternion's norm overflows: its components are not a rotation"));
    }
    Ok(SO3::from_quaternion(q[3], q[0], q[1], q[2]))
}

impl G2oProblem {
    /// Reads a g2o file.
    pub fn read(path: impl AsRef<Path>) -> Result<Self, G2oError> {
        let path = path.as_ref();
        let text = TextFileError::read(path)?;
        Self::parse(path, &text)
    }

    /// Parses g2o text; `path` is used in messages only.
    pub fn parse(path: &Path, text: &str) -> Result<Self, G2oError> {
        let mut dimension: Option<Dimension> = None;
        let mut vertices = BTreeMap::new();
        let mut edges = Vec::new();
        let mut fixed = BTreeSet::new();
        for (i, raw) in text.lines().enumerate() {
            let tokens: Vec<&str> = raw.split_whitespace().collect();
            if tokens.is_empty() || tokens[0].starts_with('#') {
                continue;
            }
            let line = Line {
                path,
                number: i + 1,
                tokens,
            };
            let tag = line.tokens[0];
            let this_dim = match tag {
                "VERTEX_SE2" | "EDGE_SE2" => Some(Dimension::Two),
                "VERTEX_SE3:QUAT" | "EDGE_SE3:QUAT" => Some(Dimension::Three),
                "FIX" => None,
                _ => {
                    return Err(line.err(format!(
                        "unknown record '{tag}' (expected VERTEX_SE2, EDGE_SE2, VERTEX_SE3:QUAT, EDGE_SE3:QUAT or FIX)"
                    )))
                }
            };
            if let Some(d) = this_dim {
                match dimension {
                    None => dimension = Some(d),
                    Some(prev) if prev != d => {
                        return Err(line.err("file mixes 2-D and 3-D records"))
                    }
                    _ => {}
                }
            }
            match tag {
                "VERTEX_SE2" => {
                    line.expect_len(5, "id x y theta")?;
                    let id = line.id(1)?;
                    let v = line.floats(2, 3)?;
                    if vertices
                        .insert(id, Value::SE2(SE2::new(v[0], v[1], v[2])))
                        .is_some()
                    {
                        return Err(line.err(format!("vertex {id} defined twice")));
                    }
                }
                "VERTEX_SE3:QUAT" => {
                    line.expect_len(9, "id x y z qx qy qz qw")?;
                    let id = line.id(1)?;
                    let v = line.floats(2, 7)?;
                    let pose =
                        SE3::new(quaternion(&line, &v[3..7])?, Vector3::new(v[0], v[1], v[2]));
                    if vertices.insert(id, Value::SE3(pose)).is_some() {
                        return Err(line.err(format!("vertex {id} defined twice")));
                    }
                }
                "EDGE_SE2" => {
                    line.expect_len(12, "id1 id2 dx dy dtheta and 6 information entries")?;
                    let (from, to) = (line.id(1)?, line.id(2)?);
                    let v = line.floats(3, 9)?;
                    let measured = Value::SE2(SE2::new(v[0], v[1], v[2]));
                    let information = upper_triangular(&v[3..9], 3);
                    edges.push(G2oEdge {
                        from,
                        to,
                        measured,
                        information,
                        line: line.number,
                    });
                }
                "EDGE_SE3:QUAT" => {
                    line.expect_len(31, "id1 id2 x y z qx qy qz qw and 21 information entries")?;
                    let (from, to) = (line.id(1)?, line.id(2)?);
                    let v = line.floats(3, 28)?;
                    let measured = Value::SE3(SE3::new(
                        quaternion(&line, &v[3..7])?,
                        Vector3::new(v[0], v[1], v[2]),
                    ));
                    let information = permute(&upper_triangular(&v[7..28], 6), &SE3_PERMUTATION);
                    edges.push(G2oEdge {
                        from,
                        to,
                        measured,
                        information,
                        line: line.number,
                    });
                }
                "FIX" => {
                    if line.tokens.len() < 2 {
                        return Err(line.err("FIX expects at least one vertex id"));
                    }
                    for k in 1..line.tokens.len() {
                        fixed.insert(line.id(k)?);
                    }
                }
                _ => unreachable!("tags are checked above"),
            }
        }
        let invalid = |message: String| G2oError::Invalid {
            path: path.to_path_buf(),
            message,
        };
        let Some(dimension) = dimension else {
            return Err(invalid("no VERTEX or EDGE records".into()));
        };
        if edges.is_empty() {
            return Err(invalid("no EDGE records".into()));
        }
        for e in &edges {
            if e.from == e.to {
                return Err(G2oError::File(TextFileError::parse(
                    path,
                    e.line,
                    format!("edge connects vertex {} to itself", e.from),
                )));
            }
            if !vertices.is_empty() {
                for id in [e.from, e.to] {
                    if !vertices.contains_key(&id) {
                        return Err(G2oError::File(TextFileError::parse(
                            path,
                            e.line,
                            format!("edge refers to vertex {id}, which has no VERTEX line"),
                        )));
                    }
                }
            }
            NoiseModel::from_information_like_gtsam(&e.information).map_err(|err| {
                G2oError::File(TextFileError::parse(
                    path,
                    e.line,
                    format!("bad information matrix: {err}"),
                ))
            })?;
        }
        Ok(G2oProblem {
            path: path.to_path_buf(),
            dimension,
            vertices,
            edges,
            fixed,
        })
    }

    /// Every vertex id that a VERTEX line or an edge names, sorted.
    pub fn vertex_ids(&self) -> Vec<u64> {
        let mut ids: BTreeSet<u64> = self.vertices.keys().copied().collect();
        for e in &self.edges {
            ids.insert(e.from);
            ids.insert(e.to);
        }
        ids.into_iter().collect()
    }

    /// The factor graph of the edges (no prior: the cost is GTSAM's graph.error()).
    pub fn graph(&self) -> Result<FactorGraph, G2oError> {
        let mut graph = FactorGraph::new();
        for e in &self.edges {
            let (noise, _) =
                NoiseModel::from_information_like_gtsam(&e.information).map_err(|err| {
                    G2oError::File(TextFileError::parse(
                        &self.path,
                        e.line,
                        format!("bad information matrix: {err}"),
                    ))
                })?;
            let kind = if e.to == e.from + 1 {
                FactorKind::Odometry
            } else {
                FactorKind::LoopClosure
            };
            match e.measured {
                Value::SE2(z) => {
                    graph.add(BetweenSE2::new(x2(e.from), x2(e.to), z), noise, None, kind)
                }
                Value::SE3(z) => {
                    graph.add(BetweenSE3::new(X(e.from), X(e.to), z), noise, None, kind)
                }
                _ => unreachable!("edges hold SE2 or SE3 measurements"),
            };
        }
        Ok(graph)
    }

    /// Lines of the edges whose information matrix is not positive definite (used
    /// as GTSAM uses them; see [`NoiseModel::from_information_like_gtsam`]).
    pub fn indefinite_edges(&self) -> Vec<usize> {
        self.edges
            .iter()
            .filter(|e| {
                !matches!(
                    NoiseModel::from_information_like_gtsam(&e.information),
                    Ok((_, true))
                )
            })
            .map(|e| e.line)
            .collect()
    }

    /// The VERTEX lines as `Values`.
    pub fn file_values(&self) -> Values {
        let mut v = Values::new();
        for (id, value) in &self.vertices {
            v.insert_value(vertex_key(*id), *value);
        }
        v
    }

    /// For files without VERTEX lines: chain the (i, i+1) edges from the identity at
    /// the smallest id, as ../shared/bench/common.py does.
    pub fn odometry_chain(&self) -> Result<Values, G2oError> {
        let mut odometry: BTreeMap<u64, &Value> = BTreeMap::new();
        for e in &self.edges {
            if e.to == e.from + 1 {
                odometry.entry(e.from).or_insert(&e.measured);
            }
        }
        let ids = self.vertex_ids();
        let mut values = Values::new();
        let mut current = match self.dimension {
            Dimension::Two => Value::SE2(SE2::identity()),
            Dimension::Three => Value::SE3(SE3::identity()),
        };
        values.insert_value(vertex_key(ids[0]), current);
        for pair in ids.windows(2) {
            let (prev, id) = (pair[0], pair[1]);
            let step = odometry
                .get(&(id - 1))
                .filter(|_| prev == id - 1)
                .ok_or_else(|| G2oError::Invalid {
                    path: self.path.clone(),
                    message: format!("cannot chain odometry: no edge {} -> {id}", id - 1),
                })?;
            current = match (current, step) {
                (Value::SE2(a), Value::SE2(b)) => Value::SE2(a.compose(b)),
                (Value::SE3(a), Value::SE3(b)) => Value::SE3(a.compose(b)),
                _ => unreachable!("edges and poses share the file's dimension"),
            };
            values.insert_value(vertex_key(id), current);
        }
        Ok(values)
    }

    /// The file's own initial guess: its VERTEX lines, or the odometry chain for an
    /// edge-only file.
    pub fn initial_values(&self) -> Result<Values, G2oError> {
        if self.vertices.is_empty() {
            self.odometry_chain()
        } else {
            Ok(self.file_values())
        }
    }

    /// The gauge to hold fixed: the FIX'ed vertices, else the smallest id.
    pub fn gauge_keys(&self) -> Vec<Key> {
        if self.fixed.is_empty() {
            self.vertex_ids()
                .first()
                .map(|id| vertex_key(*id))
                .into_iter()
                .collect()
        } else {
            self.fixed.iter().map(|id| vertex_key(*id)).collect()
        }
    }

    /// The problem as g2o text with `values` as its VERTEX lines. Numbers are
    /// written in Rust's shortest round-trip form, so reading the file back gives the
    /// same bits.
    pub fn to_g2o_string(&self, values: &Values) -> String {
        let mut out = String::new();
        for (key, value) in values.iter() {
            let id = key.index();
            match value {
                Value::SE2(p) => {
                    let _ = writeln!(
                        out,
                        "VERTEX_SE2 {id} {} {} {}",
                        p.translation.x,
                        p.translation.y,
                        p.theta()
                    );
                }
                Value::SE3(p) => {
                    let [w, x, y, z] = p.rotation.to_quaternion();
                    let t = p.translation;
                    let _ = writeln!(
                        out,
                        "VERTEX_SE3:QUAT {id} {} {} {} {x} {y} {z} {w}",
                        t.x, t.y, t.z
                    );
                }
                _ => {}
            }
        }
        for e in &self.edges {
            match &e.measured {
                Value::SE2(z) => {
                    let _ = write!(
                        out,
                        "EDGE_SE2 {} {} {} {} {}",
                        e.from,
                        e.to,
                        z.translation.x,
                        z.translation.y,
                        z.theta()
                    );
                    write_upper(&mut out, &e.information);
                }
                Value::SE3(z) => {
                    let [w, x, y, zq] = z.rotation.to_quaternion();
                    let t = z.translation;
                    let _ = write!(
                        out,
                        "EDGE_SE3:QUAT {} {} {} {} {} {x} {y} {zq} {w}",
                        e.from, e.to, t.x, t.y, t.z
                    );
                    write_upper(&mut out, &permute(&e.information, &SE3_PERMUTATION));
                }
                _ => {}
            }
        }
        for id in &self.fixed {
            let _ = writeln!(out, "FIX {id}");
        }
        out
    }

    /// Writes the problem with `values` to `path` (atomically).
    pub fn write(&self, path: impl AsRef<Path>, values: &Values) -> Result<(), G2oError> {
        let path = path.as_ref();
        super::write_atomically(path, self.to_g2o_string(values).as_bytes())
            .map_err(|error| G2oError::File(TextFileError::io(path, error)))
    }
}

fn write_upper(out: &mut String, m: &DMatrix<f64>) {
    for r in 0..m.nrows() {
        for c in r..m.ncols() {
            let _ = write!(out, " {}", m[(r, c)]);
        }
    }
    out.push('\n');
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<G2oProblem, G2oError> {
        G2oProblem::parse(Path::new("test.g2o"), text)
    }

    #[test]
    fn malformed_lines_name_file_line_and_expectation() {
        let cases = [
            (
                "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0\n",
                "test.g2o:3",
                "expects 11 fields",
            ),
            (
                "VERTEX_SE2 0 0 zero 0\n",
                "test.g2o:1",
                "expected a number, found 'zero'",
            ),
            (
                "VERTEX_SE2 0 0 0 0\nEDGE_SE2 0 7 1 0 0 1 0 0 1 0 1\n",
                "test.g2o:2",
                "vertex 7",
            ),
            (
                "VERTEX_SE2 72057594037927936 0 0 0\n",
                "test.g2o:1",
                "largest supported",
            ),
            (
                "VERTEX_XY 0 0 0\n",
                "test.g2o:1",
                "unknown record 'VERTEX_XY'",
            ),
            (
                "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 0\n",
                "test.g2o:1",
                "quaternion has zero norm",
            ),
            (
                // Each component finite, the norm not: no longer taken as a rotation.
                "VERTEX_SE3:QUAT 0 0 0 0 1e200 1e200 1e200 1e200\n",
                "test.g2o:1",
                "quaternion's norm overflows",
            ),
        ];
        for (text, place, what) in cases {
            let err = parse(text).unwrap_err().to_string();
            assert!(err.contains(place) && err.contains(what), "{err}");
        }
    }

    #[test]
    fn se3_information_is_permuted_to_rotation_first() {
        // Information diag in g2o order [t, q] = (1, 2, 3, 4, 5, 6).
        let mut text =
            String::from("VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\nVERTEX_SE3:QUAT 1 1 0 0 0 0 0 1\n");
        text.push_str("EDGE_SE3:QUAT 0 1 1 0 0 0 0 0 1");
        for r in 0..6 {
            for c in r..6 {
                text.push_str(if r == c {
                    [" 1", " 2", " 3", " 4", " 5", " 6"][r]
                } else {
                    " 0"
                });
            }
        }
        text.push('\n');
        let p = parse(&text).unwrap();
        let d: Vec<f64> = p.edges[0].information.diagonal().iter().copied().collect();
        assert_eq!(d, vec![4.0, 5.0, 6.0, 1.0, 2.0, 3.0]);
        // And it writes back in g2o order.
        let round = parse(&p.to_g2o_string(&p.file_values())).unwrap();
        assert_eq!(round.edges[0].information, p.edges[0].information);
    }
}
