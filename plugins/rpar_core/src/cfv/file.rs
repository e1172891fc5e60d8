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
            Format::Ron => ron::from_str(text)
                .map_err(|e| syntax(e.span.start.line, e.span.start.col, e.code.to_string()))?,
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
