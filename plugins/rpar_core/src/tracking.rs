//! The camera-independent half of AR tracking: marker roles and the marker map, the frame
//! composition of eq. (1), the choice between the two IPPE pose solutions, low-latency
//! smoothing (the one-euro filter), stale and lost markers that never jump when they return, a
//! frozen world when the base marker is lost, and pivot calibration of the probe tip.
//!
//! Poses here are `camera_T_marker` as OpenCV reports them (marker centre at the origin, z out
//! of the marker face) and `base_T_x` in the base marker's frame B.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector, Matrix3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

pub use crate::board::{BoardGeometry, BoardLayout, BoardMarker, BoardSpec};
use crate::pose::Pose;

/// What a marker stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MarkerRole {
    /// The robot's base and the world frame B.
    Base,
    /// An optional world marker W.
    World,
    /// The handheld probe.
    Probe,
    /// A marker on the robot's wrist.
    Wrist,
    /// Anything else.
    Other,
}

/// One marker of the map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkerSpec {
    /// Dictionary id.
    pub id: u32,
    /// Role.
    pub role: MarkerRole,
    /// Side length of the black square (m).
    pub size: f64,
    /// For the probe: the tip (or sphere centre) in the marker frame (m).
    #[serde(default)]
    pub tip: Option<[f64; 3]>,
    /// For the probe: the RMS residual (m) of the pivot calibration that gave `tip`
    /// (`rpar pivot`'s `rms_residual`); the measured tracking error adds it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pivot_rms: Option<f64>,
}

/// The marker map: dictionary and markers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkerMap {
    /// OpenCV dictionary name, such as `DICT_4X4_50`.
    pub dictionary: String,
    /// The markers.
    pub markers: Vec<MarkerSpec>,
    /// Boards: rigid groups of markers tracked as one frame (the base may be one).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub boards: Vec<BoardSpec>,
}

/// One thing the tracker follows: a marker or a board.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackedEntry {
    /// The marker's or the board's id.
    pub id: u32,
    /// Its role.
    pub role: MarkerRole,
    /// The probe tip in its frame.
    pub tip: Option<[f64; 3]>,
    /// `observed_T_frame`: the frame it stands for in the frame it is observed in (the
    /// identity for a marker, [`BoardGeometry::origin`] for a board).
    pub origin: Pose,
}

impl MarkerMap {
    /// The marker with `role` (the first, if several).
    pub fn by_role(&self, role: MarkerRole) -> Option<&MarkerSpec> {
        self.markers.iter().find(|m| m.role == role)
    }

    /// The id of the marker or board that is the base B.
    pub fn base_id(&self) -> Option<u32> {
        self.entries()
            .into_iter()
            .find(|e| e.role == MarkerRole::Base)
            .map(|e| e.id)
    }

    /// The base, when it is a board.
    pub fn base_board(&self) -> Option<&BoardSpec> {
        self.boards.iter().find(|b| b.role == MarkerRole::Base)
    }

    /// Every marker and board the tracker follows, markers first. A board whose layout does
    /// not check out (see [`MarkerMap::validate`]) is left out.
    pub fn entries(&self) -> Vec<TrackedEntry> {
        let mut out: Vec<TrackedEntry> = self
            .markers
            .iter()
            .map(|m| TrackedEntry {
                id: m.id,
                role: m.role,
                tip: m.tip,
                origin: Pose::identity(),
            })
            .collect();
        for (i, b) in self.boards.iter().enumerate() {
            if let Ok(g) = b.geometry(&format!("boards[{i}]")) {
                out.push(TrackedEntry {
                    id: b.id,
                    role: b.role,
                    tip: b.tip,
                    origin: g.origin,
                });
            }
        }
        out
    }

    /// The points a marker's or board's pose is fitted to, in its frame (a marker's four corners;
    /// the corners of a board's markers `used`, all of them when empty), and the frame it stands
    /// for in that frame: for [`tip_covariance`].
    pub fn fit_points(&self, id: u32, used: &[u32]) -> Option<(Vec<Vector3<f64>>, Pose)> {
        if let Some(m) = self.by_id(id) {
            let h = m.size / 2.0;
            let c = [(-h, h), (h, h), (h, -h), (-h, -h)];
            return Some((
                c.iter().map(|(x, y)| Vector3::new(*x, *y, 0.0)).collect(),
                Pose::identity(),
            ));
        }
        let (g, _) = self
            .board_geometries()
            .into_iter()
            .find(|(g, _)| g.id == id)?;
        let points = g
            .markers
            .iter()
            .filter(|m| used.is_empty() || used.contains(&m.id))
            .flat_map(|m| m.corners.map(Vector3::from))
            .collect();
        Some((points, g.origin))
    }

    /// The boards ready to track (those whose layout checks out).
    pub fn board_geometries(&self) -> Vec<(BoardGeometry, MarkerRole)> {
        self.boards
            .iter()
            .enumerate()
            .filter_map(|(i, b)| Some((b.geometry(&format!("boards[{i}]")).ok()?, b.role)))
            .collect()
    }

    /// The marker with `id`.
    pub fn by_id(&self, id: u32) -> Option<&MarkerSpec> {
        self.markers.iter().find(|m| m.id == id)
    }

    /// Checks the map: one base, distinct ids, positive sizes, a tip for the probe.
    pub fn validate(&self) -> Result<(), MapInvalid> {
        let invalid = |field: String, message: String| Err(MapInvalid { field, message });
        let bases = self
            .markers
            .iter()
            .filter(|m| m.role == MarkerRole::Base)
            .count()
            + self
                .boards
                .iter()
                .filter(|b| b.role == MarkerRole::Base)
                .count();
        if bases != 1 {
            return invalid(
                "markers".into(),
                "expected exactly one marker or board with role base".into(),
            );
        }
        self.validate_boards()?;
        for (i, m) in self.markers.iter().enumerate() {
            if !(m.size.is_finite() && m.size > 0.0) {
                return invalid(
                    format!("markers[{i}].size"),
                    "expected a side length > 0 m".into(),
                );
            }
            if self.markers.iter().filter(|o| o.id == m.id).count() > 1 {
                return invalid(
                    format!("markers[{i}].id"),
                    format!("id {} appears more than once", m.id),
                );
            }
            if m.pivot_rms.is_some_and(|r| !(r.is_finite() && r >= 0.0)) {
                return invalid(
                    format!("markers[{i}].pivot_rms"),
                    "expected the pivot residual in metres, ≥ 0".into(),
                );
            }
            if m.role == MarkerRole::Probe && m.tip.is_none() {
                return invalid(
                    format!("markers[{i}].tip"),
                    "the probe needs its tip offset in the marker frame".into(),
                );
            }
        }
        Ok(())
    }
}

impl MarkerMap {
    /// The probe's pivot residual (m), 0 when the map gives none.
    pub fn pivot_rms(&self) -> f64 {
        self.by_role(MarkerRole::Probe)
            .and_then(|m| m.pivot_rms)
            .unwrap_or(0.0)
    }

    /// Checks the boards: layouts that check out, board ids and board markers' ids that no other
    /// marker or board of the map uses, a tip for a probe board.
    fn validate_boards(&self) -> Result<(), MapInvalid> {
        let mut used: Vec<(u32, String)> = self
            .markers
            .iter()
            .enumerate()
            .map(|(i, m)| (m.id, format!("markers[{i}]")))
            .collect();
        for (i, b) in self.boards.iter().enumerate() {
            let field = format!("boards[{i}]");
            let g = b.geometry(&field).map_err(|e| MapInvalid {
                field: e.field,
                message: e.message,
            })?;
            let ids = std::iter::once((b.id, format!("{field}.id"))).chain(
                g.markers
                    .iter()
                    .enumerate()
                    .map(|(k, m)| (m.id, format!("{field}.layout[{k}]"))),
            );
            for (id, at) in ids {
                if let Some((_, other)) = used.iter().find(|(u, _)| *u == id) {
                    return Err(MapInvalid {
                        field: at,
                        message: format!("id {id} is already used by {other}"),
                    });
                }
                used.push((id, at));
            }
            if b.role == MarkerRole::Probe && b.tip.is_none() {
                return Err(MapInvalid {
                    field: format!("{field}.tip"),
                    message: "a probe board needs its tip offset".into(),
                });
            }
        }
        Ok(())
    }
}

/// What is wrong with a marker map: the field and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct MapInvalid {
    /// The field, such as `markers[2].tip`.
    pub field: String,
    /// What is wrong and what was expected.
    pub message: String,
}

/// A marker map file that cannot be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MarkerMapError {
    /// The file could not be read.
    #[error("{}: cannot read the marker map: {source}", path.display())]
    Read {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not RON for a marker map.
    #[error(transparent)]
    Syntax(#[from] crate::io::RonError),
    /// The map parses but cannot be tracked with.
    #[error("{}: {invalid}", path.display())]
    Invalid {
        /// The file.
        path: std::path::PathBuf,
        /// The field and what was expected.
        invalid: MapInvalid,
    },
}

/// eq. (1): `base_T_x = (camera_T_base)⁻¹ · camera_T_x`.
pub fn in_base(camera_t_base: &Pose, camera_t_x: &Pose) -> Pose {
    camera_t_base.inverse() * camera_t_x
}

/// Of the two IPPE solutions of a square marker, the one consistent with the previous pose (the
/// smaller rotation from it), or without one the one with the smaller reprojection error.
/// Returns the index (0 or 1).
pub fn choose_ippe(candidates: &[(Pose, f64)], previous: Option<&Pose>) -> usize {
    match (candidates, previous) {
        ([_], _) | ([], _) => 0,
        ([a, b, ..], Some(prev)) => {
            let da = a.0.rotation.angle_to(&prev.rotation);
            let db = b.0.rotation.angle_to(&prev.rotation);
            // Prefer the previous frame unless the reprojection says clearly otherwise.
            if (da <= db) || a.1 < 0.25 * b.1 { 0 } else { 1 }
        }
        ([a, b, ..], None) => usize::from(b.1 < a.1),
    }
}

/// Settings of the one-euro filter (Casiez, Roussel and Vogel 2012).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OneEuroSettings {
    /// Minimum cutoff frequency (Hz): smoothing at rest.
    pub min_cutoff: f64,
    /// Speed coefficient: how fast the cutoff rises with speed (less lag when moving).
    pub beta: f64,
    /// Cutoff for the speed estimate (Hz).
    pub d_cutoff: f64,
}

impl Default for OneEuroSettings {
    fn default() -> Self {
        Self {
            min_cutoff: 1.5,
            beta: 8.0,
            d_cutoff: 1.0,
        }
    }
}

fn alpha(cutoff: f64, dt: f64) -> f64 {
    let tau = 1.0 / (std::f64::consts::TAU * cutoff);
    1.0 / (1.0 + tau / dt)
}

/// A one-euro filter on poses: translation per axis, rotation by slerp with the same adaptive
/// cutoff from the angular speed.
#[derive(Clone, Debug)]
pub struct PoseFilter {
    settings: OneEuroSettings,
    state: Option<(Pose, Vector3<f64>, f64, f64)>,
}

impl PoseFilter {
    /// A filter with the given settings.
    pub fn new(settings: OneEuroSettings) -> Self {
        Self {
            settings,
            state: None,
        }
    }

    /// Forgets the history (the next sample passes through).
    pub fn reset(&mut self) {
        self.state = None;
    }

    /// Starts from `pose` as if it had been seen at `t`.
    pub fn reset_to(&mut self, pose: Pose, t: f64) {
        self.state = Some((pose, Vector3::zeros(), 0.0, t));
    }

    /// Filters a measurement taken at `t` (s).
    pub fn filter(&mut self, m: &Pose, t: f64) -> Pose {
        let s = self.settings;
        let Some((prev, dv, dw, t0)) = self.state else {
            self.state = Some((*m, Vector3::zeros(), 0.0, t));
            return *m;
        };
        let dt = (t - t0).max(1e-6);
        let v = (m.translation.vector - prev.translation.vector) / dt;
        let w = prev.rotation.angle_to(&m.rotation) / dt;
        let ad = alpha(s.d_cutoff, dt);
        let dv = dv + (v - dv) * ad;
        let dw = dw + (w - dw) * ad;
        let at = alpha(s.min_cutoff + s.beta * dv.norm(), dt);
        let ar = alpha(s.min_cutoff + s.beta * dw * 0.1, dt);
        let p = prev.translation.vector + (m.translation.vector - prev.translation.vector) * at;
        let r = prev.rotation.slerp(&m.rotation, ar);
        let out = Pose::from_parts(p.into(), r);
        self.state = Some((out, dv, dw, t));
        out
    }
}

/// Whether a marker is seen now, was seen recently, or is lost.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum MarkerStatus {
    /// Detected in this frame.
    Seen,
    /// Not detected; its last pose is held.
    Stale {
        /// Seconds since last seen.
        age: f64,
    },
    /// Not seen for longer than the timeout; the last pose is still reported, marked lost.
    Lost {
        /// Seconds since last seen.
        age: f64,
    },
    /// Never seen yet.
    Unseen,
}

/// Temporal settings of a marker track.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackSettings {
    /// Smoothing.
    pub filter: OneEuroSettings,
    /// After this long unseen (s) a marker is lost.
    pub lost_after: f64,
    /// When a marker returns, its output blends from the held pose to the new one over this
    /// long (s), so nothing downstream jumps.
    pub blend: f64,
}

impl Default for TrackSettings {
    fn default() -> Self {
        Self {
            filter: OneEuroSettings::default(),
            lost_after: 0.5,
            blend: 0.3,
        }
    }
}

/// One marker over time.
#[derive(Clone, Debug)]
pub struct MarkerTrack {
    settings: TrackSettings,
    filter: PoseFilter,
    held: Option<Pose>,
    last_seen: Option<f64>,
    blend_from: Option<(Pose, f64)>,
    status: MarkerStatus,
}

impl MarkerTrack {
    /// A new, unseen track.
    pub fn new(settings: TrackSettings) -> Self {
        Self {
            settings,
            filter: PoseFilter::new(settings.filter),
            held: None,
            last_seen: None,
            blend_from: None,
            status: MarkerStatus::Unseen,
        }
    }

    /// Feeds one frame at time `t`: the measured pose, or `None` when not detected. Returns the
    /// output pose (if ever seen) and the status.
    pub fn update(&mut self, measured: Option<&Pose>, t: f64) -> (Option<Pose>, MarkerStatus) {
        match measured {
            Some(m) => {
                let returning = !matches!(self.status, MarkerStatus::Seen | MarkerStatus::Unseen);
                if returning {
                    if let Some(h) = self.held {
                        self.blend_from = Some((h, t));
                    }
                    self.filter.reset();
                }
                let f = self.filter.filter(m, t);
                let out = match self.blend_from {
                    Some((from, t0)) if t - t0 < self.settings.blend => {
                        let k = ((t - t0) / self.settings.blend).clamp(0.0, 1.0);
                        let k = k * k * (3.0 - 2.0 * k);
                        let p = from.translation.vector.lerp(&f.translation.vector, k);
                        Pose::from_parts(p.into(), from.rotation.slerp(&f.rotation, k))
                    }
                    _ => {
                        self.blend_from = None;
                        f
                    }
                };
                self.held = Some(out);
                self.last_seen = Some(t);
                self.status = MarkerStatus::Seen;
            }
            None => {
                self.status = match self.last_seen {
                    None => MarkerStatus::Unseen,
                    Some(ls) if t - ls > self.settings.lost_after => {
                        MarkerStatus::Lost { age: t - ls }
                    }
                    Some(ls) => MarkerStatus::Stale { age: t - ls },
                };
            }
        }
        (self.held, self.status)
    }
}

/// All markers and boards of a map over time, with poses in the base frame.
#[derive(Clone, Debug)]
pub struct Tracker {
    map: MarkerMap,
    entries: Vec<TrackedEntry>,
    tracks: BTreeMap<u32, MarkerTrack>,
    camera_t_base: Option<Pose>,
}

/// One marker's (or board's) state after a frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrackedMarker {
    /// Id.
    pub id: u32,
    /// Role.
    pub role: MarkerRole,
    /// Smoothed `camera_T_marker` (for a board, its board frame F as OpenCV gives it).
    pub camera_t_marker: Option<Pose>,
    /// `base_T_marker` (eq. (1)), with the frozen base when B is not seen.
    pub base_t_marker: Option<Pose>,
    /// Status.
    pub status: MarkerStatus,
}

/// The result of one frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrackedFrame {
    /// Every marker and board of the map.
    pub markers: Vec<TrackedMarker>,
    /// The base marker is not seen: the world is frozen at its last pose.
    pub base_frozen: bool,
    /// The probe tip in the base frame, when the probe and a base pose are known.
    pub probe_tip: Option<Vector3<f64>>,
}

impl Tracker {
    /// A tracker for `map`.
    pub fn new(map: MarkerMap, settings: TrackSettings) -> Self {
        let entries = map.entries();
        let tracks = entries
            .iter()
            .map(|m| (m.id, MarkerTrack::new(settings)))
            .collect();
        Self {
            map,
            entries,
            tracks,
            camera_t_base: None,
        }
    }

    /// The map.
    pub fn map(&self) -> &MarkerMap {
        &self.map
    }

    /// `camera_T_base`, held while the base is not seen.
    pub fn camera_t_base(&self) -> Option<Pose> {
        self.camera_t_base
    }

    /// Feeds the detections of one frame (`id → camera_T_marker`, a board's id to its board
    /// frame) at time `t`.
    pub fn update(&mut self, detections: &BTreeMap<u32, Pose>, t: f64) -> TrackedFrame {
        let mut out = Vec::new();
        let mut base_seen = false;
        let mut cam_poses = Vec::new();
        for e in &self.entries {
            let Some(track) = self.tracks.get_mut(&e.id) else {
                continue;
            };
            let (pose, status) = track.update(detections.get(&e.id), t);
            if e.role == MarkerRole::Base && status == MarkerStatus::Seen {
                base_seen = true;
                self.camera_t_base = pose.map(|p| p * e.origin);
            }
            cam_poses.push((e, pose, status));
        }
        let mut probe_tip = None;
        for (e, pose, status) in cam_poses {
            let base_t = match (self.camera_t_base, pose) {
                (Some(cb), Some(p)) => Some(in_base(&cb, &p)),
                _ => None,
            };
            if e.role == MarkerRole::Probe
                && let (Some(bt), Some(tip)) = (base_t, e.tip)
            {
                probe_tip =
                    Some((bt * e.origin * nalgebra::Point3::from(Vector3::from(tip))).coords);
            }
            out.push(TrackedMarker {
                id: e.id,
                role: e.role,
                camera_t_marker: pose,
                base_t_marker: base_t,
                status,
            });
        }
        out.sort_by_key(|m| m.id);
        TrackedFrame {
            markers: out,
            base_frozen: !base_seen && self.camera_t_base.is_some(),
            probe_tip,
        }
    }
}

/// The result of a pivot calibration.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PivotResult {
    /// The tip in the probe marker's frame (m).
    pub tip: Vector3<f64>,
    /// The fixed pivot point in the frame the poses are given in (m).
    pub pivot: Vector3<f64>,
    /// RMS of `|R_i·tip + p_i − pivot|` over the poses (m).
    pub rms_residual: f64,
}

/// Pivot calibration: the probe rotates about a fixed point; solves `R_i·tip + p_i = pivot` for
/// `tip` and `pivot` by linear least squares. Needs poses with rotations spread in at least two
/// directions.
pub fn pivot_calibration(poses: &[Pose]) -> Option<PivotResult> {
    if poses.len() < 3 {
        return None;
    }
    let n = poses.len();
    let mut a = DMatrix::zeros(3 * n, 6);
    let mut b = DVector::zeros(3 * n);
    for (i, p) in poses.iter().enumerate() {
        let r: Matrix3<f64> = *p.rotation.to_rotation_matrix().matrix();
        for row in 0..3 {
            for col in 0..3 {
                a[(3 * i + row, col)] = r[(row, col)];
            }
            a[(3 * i + row, 3 + row)] = -1.0;
            b[3 * i + row] = -p.translation.vector[row];
        }
    }
    let svd = a.clone().svd(true, true);
    let s = &svd.singular_values;
    if s.iter().copied().fold(f64::INFINITY, f64::min) < 1e-6 * s.max() {
        return None;
    }
    let x = svd.solve(&b, 1e-12).ok()?;
    let tip = Vector3::new(x[0], x[1], x[2]);
    let pivot = Vector3::new(x[3], x[4], x[5]);
    let rms = (poses
        .iter()
        .map(|p| (p.rotation * tip + p.translation.vector - pivot).norm_squared())
        .sum::<f64>()
        / n as f64)
        .sqrt();
    Some(PivotResult {
        tip,
        pivot,
        rms_residual: rms,
    })
}

/// A rotation from a Rodrigues vector (OpenCV's `rvec`).
pub fn rotation_from_rvec(rvec: [f64; 3]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(Vector3::from(rvec))
}

/// The Rodrigues vector of a rotation.
pub fn rvec_from_rotation(r: &UnitQuaternion<f64>) -> [f64; 3] {
    r.scaled_axis().into()
}

impl MarkerMap {
    /// Parses a marker map (RON; `tip` may be written without `Some`); `path` names the source
    /// in errors, which give the line and column or the field.
    pub fn from_ron_str(text: &str, path: &std::path::Path) -> Result<Self, MarkerMapError> {
        let mut map: MarkerMap = crate::io::from_ron(
            text,
            path,
            "(dictionary: \"DICT_4X4_50\", markers: [(id: 0, role: base, size: 0.08), …])",
        )?;
        let dir = path.parent().unwrap_or(std::path::Path::new("."));
        for (i, b) in map.boards.iter_mut().enumerate() {
            b.read_files(dir, &format!("boards[{i}]"))
                .map_err(|e| MarkerMapError::Invalid {
                    path: path.to_path_buf(),
                    invalid: MapInvalid {
                        field: e.field,
                        message: e.message,
                    },
                })?;
        }
        map.validate().map_err(|invalid| MarkerMapError::Invalid {
            path: path.to_path_buf(),
            invalid,
        })?;
        Ok(map)
    }

    /// Loads a marker map file.
    pub fn load(path: &std::path::Path) -> Result<Self, MarkerMapError> {
        let text = std::fs::read_to_string(path).map_err(|source| MarkerMapError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_ron_str(&text, path)
    }
}

/// One frame of a probe held still: its tip in B (as the painter uses it) and `camera_T_base`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StillFrame {
    /// The tip in B (m).
    pub tip: Vector3<f64>,
    /// `camera_T_base` of the frame.
    pub camera_t_base: Pose,
    /// The covariance (m²) of the tip in B that the frame's own corner fits imply
    /// ([`tip_covariance`]), when known.
    pub fit_covariance: Option<Matrix3<f64>>,
}

/// One marker's (or board's) pose fit in a frame, for [`tip_covariance`].
#[derive(Clone, Debug, PartialEq)]
pub struct PoseFit {
    /// `camera_T_marker` as fitted.
    pub camera_t_marker: Pose,
    /// The points fitted, in the marker's frame (m): its four corners, or a board's.
    pub object: Vec<Vector3<f64>>,
    /// RMS reprojection error (px) per image coordinate, as OpenCV's `solvePnP` reports it:
    /// `sqrt(Σ|d|² / 2N)` over the N points.
    pub reproj_px: f64,
}

/// A still frame from one frame's observations: the tip in B and `camera_T_base` as tracked,
/// and the covariance that the base's and the probe's fits imply (when both were fitted this
/// frame and the focal lengths `(fx, fy)` in px are known).
pub fn still_frame(
    map: &MarkerMap,
    observations: &[crate::camera::Observation],
    tip: Vector3<f64>,
    camera_t_base: Pose,
    focal: Option<(f64, f64)>,
) -> StillFrame {
    let fit = |id: u32| {
        let o = observations.iter().find(|o| o.id == id)?;
        let (object, origin) = map.fit_points(id, &o.used)?;
        Some((
            PoseFit {
                camera_t_marker: o.camera_t_marker,
                object,
                reproj_px: o.reproj_px,
            },
            origin,
        ))
    };
    let probe = map.by_role(MarkerRole::Probe);
    let fit_covariance = match (
        focal,
        map.base_id().and_then(fit),
        probe.and_then(|p| fit(p.id)),
        probe.and_then(|p| p.tip),
    ) {
        (Some((fx, fy)), Some((b, origin)), Some((p, _)), Some(offset)) => {
            tip_covariance(&b, &p, &origin, &Vector3::from(offset), fx, fy)
        }
        _ => None,
    };
    StillFrame {
        tip,
        camera_t_base,
        fit_covariance,
    }
}

/// The covariance of a pose fit (in [`crate::pose::perturbed`]'s six parameters): the corner noise that its
/// residual implies, `σ² = 2N·rms² / (2N − 6)` for N points (rms per coordinate), through the pinhole projection's
/// Jacobian, `σ² (JᵀJ)⁻¹`. Corner errors that stay put while the probe is held still (a
/// bias, which no spread over time shows) still show as a residual.
fn fit_covariance(fit: &PoseFit, fx: f64, fy: f64) -> Option<nalgebra::Matrix6<f64>> {
    let n = fit.object.len();
    if n < 4 {
        return None;
    }
    let project = |p: &Pose| -> Option<Vec<f64>> {
        fit.object
            .iter()
            .map(|o| {
                let x = p * nalgebra::Point3::from(*o);
                (x.z > 0.0).then(|| [fx * x.x / x.z, fy * x.y / x.z])
            })
            .collect::<Option<Vec<_>>>()
            .map(|v| v.into_iter().flatten().collect())
    };
    let base = project(&fit.camera_t_marker)?;
    let h = 1e-6;
    let mut j = DMatrix::<f64>::zeros(2 * n, 6);
    for c in 0..6 {
        let mut d = [0.0; 6];
        d[c] = h;
        let moved = project(&crate::pose::perturbed(&fit.camera_t_marker, &d))?;
        for (i, (a, b)) in moved.iter().zip(&base).enumerate() {
            j[(i, c)] = (a - b) / h;
        }
    }
    let sigma2 = (2 * n) as f64 * fit.reproj_px.powi(2) / (2 * n - 6).max(1) as f64;
    let jtj: nalgebra::Matrix6<f64> = (j.transpose() * &j).fixed_view::<6, 6>(0, 0).into_owned();
    Some(jtj.try_inverse()? * sigma2)
}

/// The covariance (m²) of the probe tip in B implied by the two pose fits of a frame: each
/// fit's covariance ([`fit_covariance`]) carried to the tip `base_T_probe · tip` to first order.
/// `fx`, `fy` are the focal lengths (px).
pub fn tip_covariance(
    base: &PoseFit,
    probe: &PoseFit,
    base_origin: &Pose,
    tip: &Vector3<f64>,
    fx: f64,
    fy: f64,
) -> Option<Matrix3<f64>> {
    let tip_at = |cb: &Pose, cp: &Pose| {
        ((cb * base_origin).inverse() * cp * nalgebra::Point3::from(*tip)).coords
    };
    let (cb, cp) = (base.camera_t_marker, probe.camera_t_marker);
    let t0 = tip_at(&cb, &cp);
    let h = 1e-6;
    let jac = |which: usize| {
        let mut j = nalgebra::Matrix3x6::<f64>::zeros();
        for c in 0..6 {
            let mut d = [0.0; 6];
            d[c] = h;
            let t = if which == 0 {
                tip_at(&crate::pose::perturbed(&cb, &d), &cp)
            } else {
                tip_at(&cb, &crate::pose::perturbed(&cp, &d))
            };
            j.set_column(c, &((t - t0) / h));
        }
        j
    };
    let (jb, jp) = (jac(0), jac(1));
    let (sb, sp) = (
        fit_covariance(base, fx, fy)?,
        fit_covariance(probe, fx, fy)?,
    );
    Some(jb * sb * jb.transpose() + jp * sp * jp.transpose())
}

/// Eq. (3)'s tracking error `b`, measured on a probe held still.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackingMargin {
    /// Frames used.
    pub frames: usize,
    /// How long the probe was held (s).
    pub seconds: f64,
    /// Three times the RMS distance of the tip from its mean position in B (m).
    pub tip_3sigma: f64,
    /// The base's own jitter where the probe is: three times the RMS distance, in the camera
    /// frame, of the mean tip carried through each frame's `camera_T_base` from its mean (m).
    pub base_jitter_3sigma: f64,
    /// The radius (m) holding 99 % of the tip error that the frames' own corner fits imply
    /// ([`tip_covariance`]; [`FIT_P99`] times its RMS), 0 when the fits were not given.
    pub fit_p99: f64,
    /// The probe's pivot-calibration residual (m, the map's `pivot_rms`), 0 when the tip offset
    /// was not calibrated.
    pub pivot_residual: f64,
    /// The sum: eq. (3)'s `b` (m).
    pub b: f64,
}

/// Why a still stretch gives no margin.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MarginError {
    /// Too few frames with the probe and the base seen.
    #[error(
        "{frames} frames with the probe and the base seen; hold the probe still for at least {need}"
    )]
    TooFew {
        /// Frames seen.
        frames: usize,
        /// Frames needed.
        need: usize,
    },
    /// The tip moved: this is not a still stretch.
    #[error(
        "the tip moved {moved_mm:.0} mm while it should be held still (at most {limit_mm:.0} mm)"
    )]
    Moved {
        /// How far the tip strayed from its mean (mm).
        moved_mm: f64,
        /// The limit (mm).
        limit_mm: f64,
    },
}

/// The radius holding 99 % of a 3D normal error, in units of its RMS radius: √(χ²₃ at 0.99 / 3).
pub const FIT_P99: f64 = 1.9446;

/// The fewest frames a margin is measured from.
pub const MARGIN_MIN_FRAMES: usize = 20;

/// A tip further than this from its mean (m) means the probe was not held still.
pub const MARGIN_STILL_LIMIT: f64 = 0.02;

/// Eq. (3)'s tracking error `b` from a stretch of frames of a probe held still: the tip's
/// spread in B, the base's jitter where the tip is (each the 3σ of its RMS distance), the 3σ
/// of the tip error that the corner fits imply (the part that stays put, which no spread
/// shows), and the pivot residual, summed.
pub fn tracking_margin(
    frames: &[StillFrame],
    seconds: f64,
    pivot_residual: f64,
) -> Result<TrackingMargin, MarginError> {
    if frames.len() < MARGIN_MIN_FRAMES {
        return Err(MarginError::TooFew {
            frames: frames.len(),
            need: MARGIN_MIN_FRAMES,
        });
    }
    let n = frames.len() as f64;
    let mean: Vector3<f64> = frames.iter().map(|f| f.tip).sum::<Vector3<f64>>() / n;
    let far = frames
        .iter()
        .map(|f| (f.tip - mean).norm())
        .fold(0.0, f64::max);
    if far > MARGIN_STILL_LIMIT {
        return Err(MarginError::Moved {
            moved_mm: far * 1e3,
            limit_mm: MARGIN_STILL_LIMIT * 1e3,
        });
    }
    let rms = |v: &[Vector3<f64>]| {
        let m: Vector3<f64> = v.iter().sum::<Vector3<f64>>() / v.len() as f64;
        (v.iter().map(|p| (p - m).norm_squared()).sum::<f64>() / v.len() as f64).sqrt()
    };
    let tips: Vec<Vector3<f64>> = frames.iter().map(|f| f.tip).collect();
    let in_camera: Vec<Vector3<f64>> = frames
        .iter()
        .map(|f| (f.camera_t_base * nalgebra::Point3::from(mean)).coords)
        .collect();
    let tip_3sigma = 3.0 * rms(&tips);
    let base_jitter_3sigma = 3.0 * rms(&in_camera);
    let pivot_residual = pivot_residual.max(0.0);
    let fits: Vec<f64> = frames
        .iter()
        .filter_map(|f| f.fit_covariance.map(|c| c.trace().max(0.0)))
        .collect();
    // The fits imply a normal error in 3D: 99 % of it lies within 3.37σ of one axis, 1.945
    // times its RMS radius (√trace).
    let fit_p99 = if fits.is_empty() {
        0.0
    } else {
        FIT_P99 * (fits.iter().sum::<f64>() / fits.len() as f64).sqrt()
    };
    Ok(TrackingMargin {
        frames: frames.len(),
        seconds,
        tip_3sigma,
        base_jitter_3sigma,
        fit_p99,
        pivot_residual,
        b: tip_3sigma + base_jitter_3sigma + fit_p99 + pivot_residual,
    })
}
