//! CFV files: `{"version": 1, "spheres": [{"center": [x, y, z], "radius": r}, …]}` in JSON, or
//! the same shape in RON (`(version: 1, spheres: [(center: (x, y, z), radius: r), …])`), chosen
//! by the extension. An optional `"stroke"` per sphere keeps the painting history's grouping.
//! Writes are atomic; bad files give errors with line and column.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::{Cfv, Sphere};

/// The current file version.
pub const VERSION: u32 = 1;

/// Errors reading or writing CFV files.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CfvFileError {
    /// Reading or writing failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The text does not parse.
    #[error(
        "{path}:{line}:{column}: {message} (expected {{\"version\": 1, \"spheres\": [{{\"center\": [x, y, z], \"radius\": r}}, …]}})"
    )]
    Syntax {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What the parser said.
        message: String,
    },
    /// The content parses but is not a valid CFV.
    #[error("{path}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The extension is neither `.json` nor `.ron`.
    #[error("{path}: unknown CFV format; expected a .json or .ron file")]
    Format {
        /// The file.
        path: PathBuf,
    },
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SphereRecord {
    center: [f64; 3],
    radius: f64,
    #[serde(default, skip_serializing_if = "is_zero")]
    stroke: u32,
}

fn is_zero(v: &u32) -> bool {
    *v == 0
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CfvRecord {
    version: u32,
    spheres: Vec<SphereRecord>,
}

#[derive(Clone, Copy)]
enum Format {
    Json,
    Ron,
}

fn format_of(path: &Path) -> Result<Format, CfvFileError> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("json") => Ok(Format::Json),
        Some("ron") => Ok(Format::Ron),
        _ => Err(CfvFileError::Format {
            path: path.to_path_buf(),
        }),
    }
}

impl Cfv {
    /// Parses CFV text; `path` gives the format (by extension) and names the source in errors.
    pub fn from_str_at(text: &str, path: &Path) -> Result<Cfv, CfvFileError> {
        let syntax = |line: usize, column: usize, message: String| CfvFileError::Syntax {
            path: path.to_path_buf(),
            line,
            column,
            message,
        };
        let record: CfvRecord = match format_of(path)? {
            Format::Json => serde_json::from_str(text)
                .map_err(|e| syntax(e.line(), e.column(), e.to_string()))?,
            Format::Ron => crate::io::from_ron(text, path, "a CFV")
                .map_err(|e| syntax(e.line, e.column, e.message))?,
        };
        let invalid = |message: String| CfvFileError::Invalid {
            path: path.to_path_buf(),
            message,
        };
        if record.version != VERSION {
            return Err(invalid(format!(
                "version {} is not supported; expected {VERSION}",
                record.version
            )));
        }
        let mut spheres = Vec::with_capacity(record.spheres.len());
        for (i, s) in record.spheres.iter().enumerate() {
            if !s.center.iter().all(|v| v.is_finite()) {
                return Err(invalid(format!(
                    "spheres[{i}].center: expected three finite numbers"
                )));
            }
            if !(s.radius.is_finite() && s.radius > 0.0) {
                return Err(invalid(format!(
                    "spheres[{i}].radius: expected a radius > 0 m, found {}",
                    s.radius
                )));
            }
            spheres.push(Sphere {
                center: Vector3::from(s.center),
                radius: s.radius,
                stroke: s.stroke,
            });
        }
        Ok(Cfv::from_spheres(spheres))
    }

    /// Loads a CFV file (`.json` or `.ron`).
    pub fn load(path: &Path) -> Result<Cfv, CfvFileError> {
        format_of(path)?;
        let text = std::fs::read_to_string(path).map_err(|source| CfvFileError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_str_at(&text, path)
    }

    /// The CFV as file text in the format of `path`'s extension.
    pub fn to_string_for(&self, path: &Path) -> Result<String, CfvFileError> {
        let record = CfvRecord {
            version: VERSION,
            spheres: self
                .spheres()
                .iter()
                .map(|s| SphereRecord {
                    center: s.center.into(),
                    radius: s.radius,
                    stroke: s.stroke,
                })
                .collect(),
        };
        let invalid = |message: String| CfvFileError::Invalid {
            path: path.to_path_buf(),
            message,
        };
        match format_of(path)? {
            Format::Json => {
                serde_json::to_string_pretty(&record).map_err(|e| invalid(e.to_string()))
            }
            Format::Ron => ron::ser::to_string_pretty(&record, ron::ser::PrettyConfig::default())
                .map_err(|e| invalid(e.to_string())),
        }
    }

    /// Saves atomically (temporary file, then rename) in the format of the extension.
    pub fn save(&self, path: &Path) -> Result<(), CfvFileError> {
        let text = self.to_string_for(path)?;
        crate::io::write_atomic(path, text.as_bytes()).map_err(|source| CfvFileError::Io {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// The volume as an ASCII PLY mesh for external viewers: every sphere as an icosphere of
/// `subdivisions` (0: 12 vertices, 1: 42, 2: 162), with its stroke as a vertex property.
pub fn to_ply(cfv: &Cfv, subdivisions: usize) -> String {
    use std::fmt::Write as _;
    let (verts, faces) = icosphere(subdivisions.min(3));
    let n = cfv.len();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "ply\nformat ascii 1.0\ncomment rpar Collision-Free Volume: {n} spheres, metres, base frame B"
    );
    let _ = writeln!(s, "element vertex {}", n * verts.len());
    let _ = writeln!(
        s,
        "property float x\nproperty float y\nproperty float z\nproperty uint stroke"
    );
    let _ = writeln!(s, "element face {}", n * faces.len());
    let _ = writeln!(s, "property list uchar uint vertex_indices\nend_header");
    for sp in cfv.spheres() {
        for v in &verts {
            let p = sp.center + v * sp.radius;
            let _ = writeln!(s, "{:.6} {:.6} {:.6} {}", p.x, p.y, p.z, sp.stroke);
        }
    }
    for i in 0..n {
        let o = i * verts.len();
        for f in &faces {
            let _ = writeln!(s, "3 {} {} {}", o + f[0], o + f[1], o + f[2]);
        }
    }
    s
}

/// A unit icosphere: vertices and outward-wound triangles.
fn icosphere(subdivisions: usize) -> (Vec<nalgebra::Vector3<f64>>, Vec<[usize; 3]>) {
    use nalgebra::Vector3;
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<Vector3<f64>> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vector3::new(x, y, z).normalize())
    .collect();
    let mut f: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut mid = std::collections::HashMap::new();
        let mut next = Vec::with_capacity(f.len() * 4);
        let mut midpoint = |a: usize, b: usize, v: &mut Vec<Vector3<f64>>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                v.push(((v[a] + v[b]) / 2.0).normalize());
                v.len() - 1
            })
        };
        for [a, b, c] in f {
            let ab = midpoint(a, b, &mut v);
            let bc = midpoint(b, c, &mut v);
            let ca = midpoint(c, a, &mut v);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = next;
    }
    (v, f)
}
