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
}

/// The marker map: dictionary and markers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkerMap {
    /// OpenCV dictionary name, such as `DICT_4X4_50`.
    pub dictionary: String,
    /// The markers.
    pub markers: Vec<MarkerSpec>,
}

impl MarkerMap {
    /// The marker with `role` (the first, if several).
    pub fn by_role(&self, role: MarkerRole) -> Option<&MarkerSpec> {
        self.markers.iter().find(|m| m.role == role)
    }

    /// The marker with `id`.
    pub fn by_id(&self, id: u32) -> Option<&MarkerSpec> {
        self.markers.iter().find(|m| m.id == id)
    }

    /// Checks the map: one base, distinct ids, positive sizes, a tip for the probe.
    pub fn validate(&self) -> Result<(), MapInvalid> {
        let invalid = |field: String, message: String| Err(MapInvalid { field, message });
        if self
            .markers
            .iter()
            .filter(|m| m.role == MarkerRole::Base)
            .count()
            != 1
        {
            return invalid(
                "markers".into(),
                "expected exactly one marker with role base".into(),
            );
        }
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

/// All markers of a map over time, with poses in the base frame.
#[derive(Clone, Debug)]
pub struct Tracker {
    map: MarkerMap,
    tracks: BTreeMap<u32, MarkerTrack>,
    camera_t_base: Option<Pose>,
}

/// One marker's state after a frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrackedMarker {
    /// Id.
    pub id: u32,
    /// Role.
    pub role: MarkerRole,
    /// Smoothed `camera_T_marker`.
    pub camera_t_marker: Option<Pose>,
    /// `base_T_marker` (eq. (1)), with the frozen base when B is not seen.
    pub base_t_marker: Option<Pose>,
    /// Status.
    pub status: MarkerStatus,
}

/// The result of one frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrackedFrame {
    /// Every marker of the map.
    pub markers: Vec<TrackedMarker>,
    /// The base marker is not seen: the world is frozen at its last pose.
    pub base_frozen: bool,
    /// The probe tip in the base frame, when the probe and a base pose are known.
    pub probe_tip: Option<Vector3<f64>>,
}

impl Tracker {
    /// A tracker for `map`.
    pub fn new(map: MarkerMap, settings: TrackSettings) -> Self {
        let tracks = map
            .markers
            .iter()
            .map(|m| (m.id, MarkerTrack::new(settings)))
            .collect();
        Self {
            map,
            tracks,
            camera_t_base: None,
        }
    }

    /// The map.
    pub fn map(&self) -> &MarkerMap {
        &self.map
    }

    /// Feeds the detections of one frame (`id → camera_T_marker`) at time `t`.
    pub fn update(&mut self, detections: &BTreeMap<u32, Pose>, t: f64) -> TrackedFrame {
        let mut out = Vec::new();
        let base_id = self.map.by_role(MarkerRole::Base).map(|m| m.id);
        let mut base_seen = false;
        let mut cam_poses = BTreeMap::new();
        for m in &self.map.markers {
            let Some(track) = self.tracks.get_mut(&m.id) else {
                continue;
            };
            let (pose, status) = track.update(detections.get(&m.id), t);
            if Some(m.id) == base_id && status == MarkerStatus::Seen {
                base_seen = true;
                self.camera_t_base = pose;
            }
            cam_poses.insert(m.id, (pose, status, m.role));
        }
        let mut probe_tip = None;
        for (id, (pose, status, role)) in cam_poses {
            let base_t = match (self.camera_t_base, pose) {
                (Some(cb), Some(p)) => Some(in_base(&cb, &p)),
                _ => None,
            };
            if role == MarkerRole::Probe
                && let (Some(bt), Some(tip)) = (base_t, self.map.by_id(id).and_then(|m| m.tip))
            {
                probe_tip = Some((bt * nalgebra::Point3::from(Vector3::from(tip))).coords);
            }
            out.push(TrackedMarker {
                id,
                role,
                camera_t_marker: pose,
                base_t_marker: base_t,
                status,
            });
        }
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
        let map: MarkerMap = crate::io::from_ron(
            text,
            path,
            "(dictionary: \"DICT_4X4_50\", markers: [(id: 0, role: base, size: 0.08), …])",
        )?;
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
