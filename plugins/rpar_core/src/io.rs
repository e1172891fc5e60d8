//! File helpers shared by every stage: atomic writes (temporary file, then rename) and line and
//! column positions for error messages.

use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` atomically: a temporary file in the same folder is written, synced
/// and renamed over the target, so a reader never sees a half-written file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::InvalidInput, "no file name"))?;
    let tmp = dir.join(format!(
        ".{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// The 1-based line and column of byte `offset` in `text`.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// An error in a CSV file, with its place.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}:{line}: {message}")]
pub struct CsvError {
    /// The file.
    pub path: String,
    /// 1-based line (0 for the whole file).
    pub line: usize,
    /// What was expected.
    pub message: String,
}

/// Parses numeric CSV text with the given column names. A first line that names the columns is
/// allowed (and then must name exactly these); blank lines and lines starting with `#` are
/// skipped. Returns each row with its 1-based line number.
pub fn parse_csv(
    text: &str,
    path: &str,
    columns: &[&str],
) -> Result<Vec<(usize, Vec<f64>)>, CsvError> {
    let err = |line: usize, message: String| CsvError {
        path: path.to_string(),
        line,
        message,
    };
    let expected = columns.join(",");
    let mut rows = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let l = raw.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = l.split(',').map(str::trim).collect();
        if rows.is_empty()
            && fields.iter().any(|f| f.parse::<f64>().is_err())
            && line == first_content_line(text)
        {
            let names: Vec<String> = fields.iter().map(|f| f.to_ascii_lowercase()).collect();
            if names != columns {
                return Err(err(
                    line,
                    format!("header \"{l}\": expected the columns {expected}"),
                ));
            }
            continue;
        }
        if fields.len() != columns.len() {
            return Err(err(
                line,
                format!(
                    "expected {} columns ({expected}), found {}",
                    columns.len(),
                    fields.len()
                ),
            ));
        }
        let mut values = Vec::with_capacity(fields.len());
        for (f, name) in fields.iter().zip(columns) {
            match f.parse::<f64>() {
                Ok(v) if v.is_finite() => values.push(v),
                _ => {
                    return Err(err(
                        line,
                        format!("column {name}: \"{f}\" is not a finite number"),
                    ));
                }
            }
        }
        rows.push((line, values));
    }
    if rows.is_empty() {
        return Err(err(0, format!("no data rows; expected columns {expected}")));
    }
    Ok(rows)
}

fn first_content_line(text: &str) -> usize {
    text.lines()
        .position(|l| {
            let l = l.trim();
            !l.is_empty() && !l.starts_with('#')
        })
        .map_or(0, |i| i + 1)
}

/// The text of a CSV file and its name for errors.
fn read_text(path: &Path) -> Result<(String, String), CsvError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| CsvError {
        path: name.clone(),
        line: 0,
        message: e.to_string(),
    })?;
    Ok((name, text))
}

/// Reads and parses a numeric CSV file (see [`parse_csv`]).
pub fn read_csv(path: &Path, columns: &[&str]) -> Result<Vec<(usize, Vec<f64>)>, CsvError> {
    let (name, text) = read_text(path)?;
    parse_csv(&text, &name, columns)
}

/// Formats rows as CSV with a header.
pub fn format_csv(columns: &[&str], rows: impl IntoIterator<Item = Vec<f64>>) -> String {
    let mut out = columns.join(",");
    out.push('\n');
    for r in rows {
        let line: Vec<String> = r.iter().map(|v| format!("{v}")).collect();
        out.push_str(&line.join(","));
        out.push('\n');
    }
    out
}

/// A RON file that does not parse: the place and what the parser wanted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}:{line}:{column}: {message} (expected {expected})", path.display())]
pub struct RonError {
    /// The file.
    pub path: std::path::PathBuf,
    /// 1-based line.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// What the parser said.
    pub message: String,
    /// What the file should hold, for the reader (a short example).
    pub expected: &'static str,
}

/// Parses RON `text` read from `path` into `T`. `Some` may be left out (`tip: (0, 0, 0.1)`);
/// an error names the file, line and column, and `expected`.
pub fn from_ron<T: serde::de::DeserializeOwned>(
    text: &str,
    path: &Path,
    expected: &'static str,
) -> Result<T, RonError> {
    ron::Options::default()
        .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
        .from_str(text)
        .map_err(|e| RonError {
            path: path.to_path_buf(),
            line: e.span.start.line,
            column: e.span.start.col,
            message: e.code.to_string(),
            expected,
        })
}

/// The columns of a joint path CSV for an `n`-joint robot: `t` (s) and `q1..qn` (rad).
pub fn path_columns(n: usize) -> Vec<String> {
    std::iter::once("t".to_string())
        .chain((1..=n).map(|i| format!("q{i}")))
        .collect()
}

/// A timed joint path as CSV with [`path_columns`].
pub fn path_csv(t: &[f64], q: &[crate::Joints]) -> String {
    let n = q.first().map_or(6, |q| q.len());
    let cols = path_columns(n);
    let cols: Vec<&str> = cols.iter().map(String::as_str).collect();
    let rows = t.iter().zip(q).map(|(t, q)| {
        let mut r = vec![*t];
        r.extend(q.iter());
        r
    });
    format_csv(&cols, rows)
}

/// Reads a joint path CSV ([`path_columns`] for 6 or 7 joints, told by the header): times (s),
/// which must not go backwards, and joints (rad). An empty path is refused.
pub fn read_path(path: &Path) -> Result<(Vec<f64>, Vec<crate::Joints>), CsvError> {
    let (name, text) = read_text(path)?;
    let header = text.lines().next().unwrap_or("");
    let n = header.split(',').count().saturating_sub(1);
    let n = if n == crate::joints::MAX_DOF {
        n
    } else {
        crate::joints::MIN_DOF
    };
    let cols = path_columns(n);
    let cols: Vec<&str> = cols.iter().map(String::as_str).collect();
    let rows = parse_csv(&text, &name, &cols)?;
    let mut t: Vec<f64> = Vec::with_capacity(rows.len());
    let mut q = Vec::with_capacity(rows.len());
    for (line, r) in rows {
        if t.last().is_some_and(|l| r[0] < *l) {
            return Err(CsvError {
                path: name.clone(),
                line,
                message: format!("time {} goes backwards", r[0]),
            });
        }
        t.push(r[0]);
        q.push(crate::Joints::from_slice(&r[1..=n]));
    }
    if t.is_empty() {
        return Err(CsvError {
            path: path.display().to_string(),
            line: 0,
            message: "expected at least one sample".into(),
        });
    }
    Ok((t, q))
}
