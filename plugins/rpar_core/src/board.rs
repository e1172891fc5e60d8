//! Marker boards: rigid groups of markers with a known layout, tracked as one frame (the base B
//! as a board survives a hand over most of it). A board is OpenCV's grid board, a ChArUco
//! board, or any layout of square markers given by their four 3D corners, written inline, in
//! rpar's RON or in the YAML that the ArUco library writes (`aruco_bc_markers`).
//!
//! The board frame F is the frame the corners are given in, as OpenCV 4.6 defines it for its
//! boards: origin at the top-left corner of the printed board, x to the right, y down the page
//! and z into the board. The frame a board stands for (B for the base) is `F · origin`; by
//! default its z axis is turned out of the board face, so that a robot stands upright on it.

use std::path::{Path, PathBuf};

use nalgebra::{Point3, Rotation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::pose::{self, Pose};
use crate::tracking::MarkerRole;

/// One marker of a board: its id and four corners in the board frame (m), in OpenCV's order
/// (top-left, top-right, bottom-right, bottom-left of the marker as printed).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoardMarker {
    /// Dictionary id.
    pub id: u32,
    /// The four corners (m).
    pub corners: [[f64; 3]; 4],
}

/// How a board's markers are laid out.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BoardLayout {
    /// OpenCV's grid board (`aruco::GridBoard::create`): `markers_x × markers_y` markers of
    /// side `marker`, `separation` apart, ids from `first_id` row by row.
    Grid {
        /// Markers across.
        markers_x: u32,
        /// Markers down.
        markers_y: u32,
        /// Marker side (m).
        marker: f64,
        /// Gap between markers (m).
        separation: f64,
        /// The top-left marker's id.
        #[serde(default)]
        first_id: u32,
    },
    /// A ChArUco board (`aruco::CharucoBoard::create`): `squares_x × squares_y` chessboard
    /// squares of side `square`, a marker of side `marker` in each white square, ids from
    /// `first_id`.
    Charuco {
        /// Squares across.
        squares_x: u32,
        /// Squares down.
        squares_y: u32,
        /// Square side (m).
        square: f64,
        /// Marker side (m).
        marker: f64,
        /// The first marker's id.
        #[serde(default)]
        first_id: u32,
    },
    /// Every marker's corners.
    Markers(Vec<BoardMarker>),
    /// A layout file, relative to the marker map: the ArUco library's YAML (`.yml`, `.yaml`)
    /// or rpar's RON (`(markers: [(id: 1, corners: [(x, y, z), …]), …])`). Read when the map is
    /// loaded, and replaced by its markers.
    File(PathBuf),
}

/// A board of the marker map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoardSpec {
    /// The board's own id, reported with its pose; it must differ from every marker id of the
    /// map (the dictionary's size or more is safe).
    pub id: u32,
    /// What the board stands for: `base` makes it the world frame B.
    pub role: MarkerRole,
    /// Its markers.
    pub layout: BoardLayout,
    /// The frame the board stands for, in the board frame F: `(xyz m, rpy degrees)`. Without
    /// it, F's origin and x axis with z out of the board face.
    #[serde(default)]
    pub origin: Option<([f64; 3], [f64; 3])>,
    /// For a probe board: the tip in the frame it stands for (m).
    #[serde(default)]
    pub tip: Option<[f64; 3]>,
}

/// A board's layout that cannot be used: the field or file line, and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct BoardInvalid {
    /// Where: a field such as `boards[0].layout` or `board.yml:12`.
    pub field: String,
    /// What is wrong and what was expected.
    pub message: String,
}

fn invalid<T>(field: impl Into<String>, message: impl Into<String>) -> Result<T, BoardInvalid> {
    Err(BoardInvalid {
        field: field.into(),
        message: message.into(),
    })
}

/// A board ready to track: its markers with their poses in F, and the frame it stands for.
#[derive(Clone, Debug, PartialEq)]
pub struct BoardGeometry {
    /// The board's id.
    pub id: u32,
    /// Its markers, in layout order.
    pub markers: Vec<BoardMarker>,
    /// Each marker's side (m) and `board_T_marker` (marker centre, z out of its face, as a
    /// single marker's pose is given).
    pub marker_frames: Vec<(f64, Pose)>,
    /// `board_T_frame`: the frame the board stands for.
    pub origin: Pose,
}

impl BoardGeometry {
    /// The index of the marker with `id`.
    pub fn index_of(&self, id: u32) -> Option<usize> {
        self.markers.iter().position(|m| m.id == id)
    }

    /// The corners of the board's outline in F: the box of its markers' corners in the board
    /// plane, in OpenCV's corner order.
    pub fn outline(&self) -> [[f64; 3]; 4] {
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        let mut z = 0.0;
        for m in &self.markers {
            for c in &m.corners {
                x0 = x0.min(c[0]);
                y0 = y0.min(c[1]);
                x1 = x1.max(c[0]);
                y1 = y1.max(c[1]);
                z += c[2];
            }
        }
        z /= (4 * self.markers.len().max(1)) as f64;
        [[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]]
    }

    /// The least gap (m) between two markers' squares in the board plane (the width of white
    /// around each marker is half of it), or `None` for a single marker.
    pub fn least_gap(&self) -> Option<f64> {
        let boxes: Vec<[f64; 4]> = self
            .markers
            .iter()
            .map(|m| {
                let xs = m.corners.map(|c| c[0]);
                let ys = m.corners.map(|c| c[1]);
                [
                    xs.iter().copied().fold(f64::MAX, f64::min),
                    xs.iter().copied().fold(f64::MIN, f64::max),
                    ys.iter().copied().fold(f64::MAX, f64::min),
                    ys.iter().copied().fold(f64::MIN, f64::max),
                ]
            })
            .collect();
        let mut best: Option<f64> = None;
        for (i, a) in boxes.iter().enumerate() {
            for b in &boxes[i + 1..] {
                let dx = (b[0] - a[1]).max(a[0] - b[1]).max(0.0);
                let dy = (b[2] - a[3]).max(a[2] - b[3]).max(0.0);
                let gap = dx.max(dy);
                best = Some(best.map_or(gap, |g: f64| g.min(gap)));
            }
        }
        best
    }
}

/// A marker's side and `board_T_marker` from its four corners in F, when they form a square.
fn marker_frame(m: &BoardMarker) -> Option<(f64, Pose)> {
    let p = m.corners.map(Vector3::from);
    let sides: Vec<f64> = (0..4).map(|k| (p[(k + 1) % 4] - p[k]).norm()).collect();
    let side = sides.iter().sum::<f64>() / 4.0;
    if !(side.is_finite() && side > 0.0) || sides.iter().any(|s| (s - side).abs() > 0.01 * side) {
        return None;
    }
    let x = (p[1] - p[0]).normalize();
    let up = p[0] - p[3];
    let z = x.cross(&up);
    if z.norm() < 0.9 * side {
        return None;
    }
    let z = z.normalize();
    let y = z.cross(&x);
    // The diagonals of a square meet at right angles, and are √2 · side long.
    let diag = (p[2] - p[0]).norm();
    if (diag - side * std::f64::consts::SQRT_2).abs() > 0.01 * side {
        return None;
    }
    let centre = (p[0] + p[1] + p[2] + p[3]) / 4.0;
    let r = Rotation3::from_basis_unchecked(&[x, y, z]);
    Some((
        side,
        Pose::from_parts(centre.into(), UnitQuaternion::from_rotation_matrix(&r)),
    ))
}

/// The markers of OpenCV 4.6's grid board.
fn grid_markers(nx: u32, ny: u32, marker: f64, sep: f64, first: u32) -> Vec<BoardMarker> {
    let mut out = Vec::new();
    for y in 0..ny {
        for x in 0..nx {
            let x0 = f64::from(x) * (marker + sep);
            let y0 = f64::from(y) * (marker + sep);
            out.push(BoardMarker {
                id: first + y * nx + x,
                corners: [
                    [x0, y0, 0.0],
                    [x0 + marker, y0, 0.0],
                    [x0 + marker, y0 + marker, 0.0],
                    [x0, y0 + marker, 0.0],
                ],
            });
        }
    }
    out
}

/// The markers of OpenCV 4.6's ChArUco board: one centred in each white square, the top-left
/// square being black.
fn charuco_markers(sx: u32, sy: u32, square: f64, marker: f64, first: u32) -> Vec<BoardMarker> {
    let d = (square - marker) / 2.0;
    let mut out = Vec::new();
    let mut id = first;
    for y in 0..sy {
        for x in 0..sx {
            if y % 2 == x % 2 {
                continue;
            }
            let x0 = f64::from(x) * square + d;
            let y0 = f64::from(y) * square + d;
            out.push(BoardMarker {
                id,
                corners: [
                    [x0, y0, 0.0],
                    [x0 + marker, y0, 0.0],
                    [x0 + marker, y0 + marker, 0.0],
                    [x0, y0 + marker, 0.0],
                ],
            });
            id += 1;
        }
    }
    out
}

impl BoardLayout {
    /// The markers of a layout that is not a file.
    pub fn markers(&self) -> Vec<BoardMarker> {
        match self {
            Self::Grid {
                markers_x,
                markers_y,
                marker,
                separation,
                first_id,
            } => grid_markers(*markers_x, *markers_y, *marker, *separation, *first_id),
            Self::Charuco {
                squares_x,
                squares_y,
                square,
                marker,
                first_id,
            } => charuco_markers(*squares_x, *squares_y, *square, *marker, *first_id),
            Self::Markers(m) => m.clone(),
            Self::File(_) => Vec::new(),
        }
    }

    /// Checks the numbers of a grid or ChArUco layout.
    fn check_numbers(&self, field: &str) -> Result<(), BoardInvalid> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        match self {
            Self::Grid {
                markers_x,
                markers_y,
                marker,
                separation,
                ..
            } => {
                if *markers_x == 0 || *markers_y == 0 {
                    return invalid(field, "grid: expected at least one marker across and down");
                }
                if !(positive(*marker) && separation.is_finite() && *separation >= 0.0) {
                    return invalid(
                        field,
                        "grid: expected a marker side > 0 m and a separation ≥ 0 m",
                    );
                }
            }
            Self::Charuco {
                squares_x,
                squares_y,
                square,
                marker,
                ..
            } => {
                if *squares_x < 2 || *squares_y < 2 {
                    return invalid(field, "charuco: expected at least 2×2 squares");
                }
                if !(positive(*square) && positive(*marker) && marker < square) {
                    return invalid(field, "charuco: expected 0 < marker < square (m)");
                }
            }
            Self::Markers(_) | Self::File(_) => {}
        }
        Ok(())
    }
}

/// `F_T_frame` for a board whose markers face `face` (their mean z axis in F): the identity when
/// it is F's own z, else a half turn about F's x axis.
fn default_origin(face: &Vector3<f64>) -> Pose {
    if face.z >= 0.0 {
        Pose::identity()
    } else {
        Pose::from_parts(
            Point3::origin().into(),
            UnitQuaternion::from_axis_angle(
                &Unit::new_normalize(Vector3::x()),
                std::f64::consts::PI,
            ),
        )
    }
}

impl BoardSpec {
    /// The board ready to track, or what is wrong with its layout; `field` names it in errors
    /// (such as `boards[0]`). A `File` layout must have been read first
    /// ([`BoardSpec::read_files`]).
    pub fn geometry(&self, field: &str) -> Result<BoardGeometry, BoardInvalid> {
        let lf = format!("{field}.layout");
        if let BoardLayout::File(p) = &self.layout {
            return invalid(
                lf,
                format!("the layout file {} has not been read", p.display()),
            );
        }
        self.layout.check_numbers(&lf)?;
        let markers = self.layout.markers();
        if markers.is_empty() {
            return invalid(lf, "expected at least one marker");
        }
        let mut frames = Vec::with_capacity(markers.len());
        for (i, m) in markers.iter().enumerate() {
            if m.corners.iter().flatten().any(|v| !v.is_finite()) {
                return invalid(
                    format!("{lf}[{i}]"),
                    format!("marker {}: a corner is not a finite number", m.id),
                );
            }
            if markers[..i].iter().any(|o| o.id == m.id) {
                return invalid(
                    format!("{lf}[{i}]"),
                    format!("marker {} appears twice", m.id),
                );
            }
            let f = marker_frame(m).ok_or_else(|| BoardInvalid {
                field: format!("{lf}[{i}]"),
                message: format!(
                    "marker {}: expected four corners of a square (top-left, top-right, bottom-right, bottom-left, sides equal within 1 %)",
                    m.id
                ),
            })?;
            frames.push(f);
        }
        let face: Vector3<f64> = frames.iter().map(|(_, p)| pose::z_axis(p)).sum();
        let origin = match self.origin {
            Some((xyz, rpy)) => {
                if xyz.iter().chain(rpy.iter()).any(|v| !v.is_finite()) {
                    return invalid(
                        format!("{field}.origin"),
                        "expected finite (xyz m, rpy degrees)",
                    );
                }
                pose::from_xyz_rpy(xyz, rpy.map(f64::to_radians))
            }
            None => default_origin(&face),
        };
        Ok(BoardGeometry {
            id: self.id,
            markers,
            marker_frames: frames,
            origin,
        })
    }

    /// Replaces a `File` layout by the markers it holds, the path taken relative to `dir`.
    pub fn read_files(&mut self, dir: &Path, field: &str) -> Result<(), BoardInvalid> {
        if let BoardLayout::File(p) = &self.layout {
            let path = dir.join(p);
            let markers = read_layout(&path).map_err(|e| BoardInvalid {
                field: format!("{field}.layout"),
                message: e.to_string(),
            })?;
            self.layout = BoardLayout::Markers(markers);
        }
        Ok(())
    }
}

/// A layout file that cannot be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LayoutError {
    /// The file could not be read.
    #[error("{}: cannot read the board layout: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The RON does not parse.
    #[error(transparent)]
    Ron(#[from] crate::io::RonError),
    /// The YAML is not the ArUco library's board layout.
    #[error("{}:{line}: {message}", path.display())]
    Yaml {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong and what was expected.
        message: String,
    },
}

/// rpar's RON board layout.
#[derive(Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct LayoutFile {
    markers: Vec<BoardMarker>,
}

/// Reads a layout file: the ArUco library's YAML (`.yml`/`.yaml`) or rpar's RON.
pub fn read_layout(path: &Path) -> Result<Vec<BoardMarker>, LayoutError> {
    let text = std::fs::read_to_string(path).map_err(|source| LayoutError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let yaml = matches!(
        path.extension().and_then(|e| e.to_str()),
        Some("yml" | "yaml")
    );
    if yaml {
        parse_aruco_yaml(&text, path)
    } else {
        let f: LayoutFile = crate::io::from_ron(
            &text,
            path,
            "(markers: [(id: 1, corners: [(x, y, z), (x, y, z), (x, y, z), (x, y, z)]), …])",
        )?;
        Ok(f.markers)
    }
}

/// Parses the ArUco library's board layout YAML: `aruco_bc_markers:` followed by entries
/// `{ id:N, corners:[ [x, y, z], [x, y, z], [x, y, z], [x, y, z] ] }`, which may wrap lines.
pub fn parse_aruco_yaml(text: &str, path: &Path) -> Result<Vec<BoardMarker>, LayoutError> {
    let err = |line: usize, message: String| LayoutError::Yaml {
        path: path.to_path_buf(),
        line,
        message,
    };
    let line_of = |offset: usize| text[..offset].matches('\n').count() + 1;
    let start = text.find("aruco_bc_markers:").ok_or_else(|| {
        err(
            1,
            "expected `aruco_bc_markers:` with a list of `{ id:N, corners:[[x, y, z] × 4] }`"
                .into(),
        )
    })?;
    let declared = text.find("aruco_bc_nmarkers:").and_then(|i| {
        text[i + "aruco_bc_nmarkers:".len()..]
            .split_whitespace()
            .next()
            .and_then(|w| w.parse::<usize>().ok())
    });
    let body = &text[start..];
    let mut out = Vec::new();
    let mut pos = 0;
    while let Some(rel) = body[pos..].find("id:") {
        let at = start + pos + rel;
        let after = &body[pos + rel + 3..];
        let digits: String = after
            .trim_start()
            .chars()
            .take_while(char::is_ascii_digit)
            .collect();
        let id: u32 = digits.parse().map_err(|_| {
            err(
                line_of(at),
                "expected `id:` followed by a whole number".into(),
            )
        })?;
        let c_rel = after.find("corners:").ok_or_else(|| {
            err(
                line_of(at),
                format!("marker {id}: expected `corners:` after its id"),
            )
        })?;
        let list = &after[c_rel + "corners:".len()..];
        // The corners' list ends at the bracket that closes the first one.
        let mut depth = 0usize;
        let mut end = None;
        for (k, ch) in list.char_indices() {
            match ch {
                '[' => depth += 1,
                ']' => {
                    depth = depth.saturating_sub(1);
                    if depth == 0 {
                        end = Some(k);
                        break;
                    }
                }
                '}' if depth == 0 => break,
                _ => {}
            }
        }
        let end = end.ok_or_else(|| {
            err(
                line_of(at),
                format!("marker {id}: expected `corners:[ [x, y, z] × 4 ]`"),
            )
        })?;
        let numbers: Result<Vec<f64>, _> = list[..end]
            .split(|c: char| c == '[' || c == ']' || c == ',' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .map(str::parse::<f64>)
            .collect();
        let numbers = numbers.map_err(|_| {
            err(
                line_of(at),
                format!("marker {id}: a corner coordinate is not a number"),
            )
        })?;
        if numbers.len() != 12 || numbers.iter().any(|v| !v.is_finite()) {
            return Err(err(
                line_of(at),
                format!(
                    "marker {id}: expected four corners of three finite numbers, found {} numbers",
                    numbers.len()
                ),
            ));
        }
        let mut corners = [[0.0; 3]; 4];
        for (k, c) in corners.iter_mut().enumerate() {
            *c = [numbers[3 * k], numbers[3 * k + 1], numbers[3 * k + 2]];
        }
        out.push(BoardMarker { id, corners });
        pos += rel + 3 + c_rel + end;
    }
    if out.is_empty() {
        return Err(err(
            line_of(start),
            "expected at least one `{ id:N, corners:[…] }` entry".into(),
        ));
    }
    if let Some(n) = declared
        && n != out.len()
    {
        return Err(err(
            line_of(start),
            format!(
                "aruco_bc_nmarkers says {n} markers, the list has {}",
                out.len()
            ),
        ));
    }
    Ok(out)
}
