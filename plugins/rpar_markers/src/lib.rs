//! The markers plugin: one [`Marker`] entity per marker of the map, updated from camera
//! detections through the core tracker (smoothing, stale and lost states, base-frame poses by
//! eq. (1)) in `AppSystems::Track`; the AR camera placed from base marker B; the probe pose; and,
//! with the synthetic camera, the mouse and keyboard driving the probe (`AppSystems::Probe`).
//!
//! | state | kind | written by |
//! | --- | --- | --- |
//! | [`TrackingConfig`] | resource | the app, from the scene, before start-up |
//! | [`PointerCaptured`] | resource | this plugin, from the UI's [`PanelCapture`] messages |
//! | [`MarkerTracker`], [`WorldState`], [`ProbeState`], [`MouseProbe`] | resources | this plugin |
//! | [`Marker`], [`MarkerState`] | components | this plugin |
//! | [`ProbeAction`] (paint, erase, record) | resources | this plugin, from keys and [`LatchProbeAction`] messages |
//! | [`TrackingErrorMeasurement`] | resource | this plugin, from [`MeasureTrackingError`] messages |
//! | `rpar_camera::MarkerObservations` | message | read here |
//! | `rpar_camera::PlaceProbe` | message | written here (mouse probe) |

pub mod action;
pub mod margin;
pub mod mouse;

use std::collections::BTreeMap;

use bevy::prelude::*;
use nalgebra::Vector3;
use rpar_camera::{ArCamera, MarkerObservations};
use rpar_core::pose::Pose;
use rpar_core::tracking::{MarkerMap, MarkerRole, MarkerStatus, TrackSettings, Tracker};
use rpar_schedule::AppSystems;
use rpar_schedule::convert::{camera_transform, transform_from_pose};

pub use action::{Erase, LatchProbeAction, Paint, ProbeAction, ProbeActionKind, Record};
pub use margin::{MeasureTrackingError, TrackingErrorMeasurement};
pub use mouse::MouseProbe;

/// The marker map and the temporal settings of tracking, from the scene.
#[derive(Resource, Clone, Debug)]
pub struct TrackingConfig {
    /// Dictionary, ids, roles, sizes, probe tip.
    pub map: MarkerMap,
    /// Smoothing and loss timeouts.
    pub settings: TrackSettings,
}

/// A panel has the pointer or the keyboard: the mouse probe and the probe actions' keys must
/// ignore them. Kept from the UI's [`PanelCapture`] messages.
#[derive(Resource, Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct PointerCaptured {
    /// A panel wants the pointer.
    pub pointer: bool,
    /// A panel wants the keyboard.
    pub keyboard: bool,
}

/// What the panels want this frame, sent by the UI plugin.
#[derive(Message, Debug, Clone, Copy, PartialEq, Eq)]
pub struct PanelCapture(pub PointerCaptured);

fn take_capture(mut captures: MessageReader<PanelCapture>, mut captured: ResMut<PointerCaptured>) {
    if let Some(c) = captures.read().last() {
        captured.set_if_neq(c.0);
    }
}

/// The markers plugin's systems, each inside its `AppSystems` phase.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MarkersSystems {
    /// Detections into marker, world and probe states (in `AppSystems::Track`).
    Track,
    /// The probe actions' keys and latches (in `AppSystems::Track`, after tracking).
    Input,
    /// The mouse and keyboard drive the synthetic probe (in `AppSystems::Probe`).
    Probe,
    /// Camera and marker transforms, marker gizmos (in `AppSystems::Present`).
    Present,
}

/// A fiducial marker of the map.
#[derive(Component, Debug, Clone, Copy)]
#[require(Transform, Visibility, MarkerState)]
pub struct Marker {
    /// Dictionary id.
    pub id: u32,
    /// What it marks.
    pub role: MarkerRole,
    /// Side (m).
    pub size: f64,
}

/// A marker's tracked state.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct MarkerState {
    /// `base_T_marker`, held while stale or lost.
    pub base_t_marker: Option<Pose>,
    /// Smoothed `camera_T_marker`.
    pub camera_t_marker: Option<Pose>,
    /// Seen, stale (with age), lost or never seen.
    pub status: MarkerStatus,
    /// For a board: how many of its markers gave this frame's pose, and how many it has.
    pub members: Option<(u32, u32)>,
}

impl Default for MarkerState {
    fn default() -> Self {
        Self {
            base_t_marker: None,
            camera_t_marker: None,
            status: MarkerStatus::Unseen,
            members: None,
        }
    }
}

/// The world frame's state: where the camera is relative to base marker B.
#[derive(Resource, Debug, Clone, Copy, Default, PartialEq)]
pub struct WorldState {
    /// `camera_T_base` (OpenCV camera axes), frozen while B is not seen.
    pub camera_t_base: Option<Pose>,
    /// B is not seen now: the world is frozen and the user is told.
    pub base_frozen: bool,
    /// Time of the last tracked frame (s).
    pub time: f64,
    /// Frames tracked.
    pub frames: u64,
}

/// The probe's state in the base frame.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct ProbeState {
    /// `base_T_probe` (the marker), held while stale or lost.
    pub base_t_probe: Option<Pose>,
    /// The tip (sphere centre) in the base frame.
    pub tip: Option<Vector3<f64>>,
    /// The probe marker's status.
    pub status: MarkerStatus,
    /// The tip in the marker frame, from the map.
    pub tip_offset: Vector3<f64>,
}

impl Default for ProbeState {
    fn default() -> Self {
        Self {
            base_t_probe: None,
            tip: None,
            status: MarkerStatus::Unseen,
            tip_offset: Vector3::zeros(),
        }
    }
}

impl ProbeState {
    /// The probe is usable: seen now, or stale for less than the loss timeout.
    pub fn live(&self) -> bool {
        matches!(self.status, MarkerStatus::Seen | MarkerStatus::Stale { .. })
            && self.base_t_probe.is_some()
    }
}

/// The core tracker.
#[derive(Resource, Debug, Clone)]
pub struct MarkerTracker(pub Tracker);

/// A loaded scene's marker map and tracking settings, in place of the running ones: the markers
/// and the tracker start again from them.
#[derive(Message, Debug, Clone)]
pub struct SetTracking(pub TrackingConfig);

/// The markers plugin.
pub struct MarkersPlugin;

impl Plugin for MarkersPlugin {
    fn build(&self, app: &mut App) {
        app.add_message::<MarkerObservations>()
            .init_resource::<WorldState>()
            .init_resource::<ProbeState>()
            .init_resource::<MouseProbe>()
            .add_message::<rpar_camera::PlaceProbe>()
            .init_resource::<PointerCaptured>()
            .init_resource::<TrackingErrorMeasurement>()
            .add_message::<MeasureTrackingError>()
            .add_message::<PanelCapture>()
            .add_message::<SetTracking>()
            .configure_sets(
                Update,
                (
                    MarkersSystems::Track.in_set(AppSystems::Track),
                    MarkersSystems::Input
                        .in_set(AppSystems::Track)
                        .after(MarkersSystems::Track),
                    MarkersSystems::Probe.in_set(AppSystems::Probe),
                    MarkersSystems::Present.in_set(AppSystems::Present),
                ),
            )
            .add_systems(PreStartup, spawn_markers);
        action::add_probe_action::<Paint>(app);
        action::add_probe_action::<Erase>(app);
        action::add_probe_action::<Record>(app);
        app.add_systems(
            Update,
            (
                (retrack, track, take_capture)
                    .chain()
                    .in_set(MarkersSystems::Track),
                margin::measure.in_set(MarkersSystems::Track).after(track),
                mouse::drive_probe.in_set(MarkersSystems::Probe),
                (place_camera, place_markers).in_set(MarkersSystems::Present),
                draw_markers
                    .in_set(MarkersSystems::Present)
                    .run_if(resource_exists::<GizmoConfigStore>),
            ),
        );
    }
}

/// Spawns the map's markers and the tracker.
fn spawn_markers(
    mut commands: Commands,
    config: Option<Res<TrackingConfig>>,
    mut probe: ResMut<ProbeState>,
) {
    let Some(config) = config else { return };
    spawn_from(&mut commands, &config, &mut probe);
}

/// A loaded scene's map: the markers despawned, the tracker and the world started again.
fn retrack(
    mut commands: Commands,
    mut requests: MessageReader<SetTracking>,
    markers: Query<Entity, With<Marker>>,
    mut probe: ResMut<ProbeState>,
    mut world: ResMut<WorldState>,
) {
    let Some(SetTracking(config)) = requests.read().last() else {
        return;
    };
    for e in &markers {
        commands.entity(e).despawn();
    }
    *probe = ProbeState::default();
    *world = WorldState::default();
    spawn_from(&mut commands, config, &mut probe);
    commands.insert_resource(config.clone());
}

/// The tracker, and one entity per marker and board of the map.
fn spawn_from(commands: &mut Commands, config: &TrackingConfig, probe: &mut ProbeState) {
    commands.insert_resource(MarkerTracker(Tracker::new(
        config.map.clone(),
        config.settings,
    )));
    for m in &config.map.markers {
        commands.spawn((
            Name::new(format!("marker {} ({:?})", m.id, m.role)),
            Marker {
                id: m.id,
                role: m.role,
                size: m.size,
            },
        ));
        if m.role == MarkerRole::Probe {
            probe.tip_offset = m.tip.map_or(Vector3::zeros(), Vector3::from);
        }
    }
    for (g, role) in config.map.board_geometries() {
        let [a, _, c, _] = g.outline();
        commands.spawn((
            Name::new(format!("board {} ({role:?})", g.id)),
            Marker {
                id: g.id,
                role,
                size: (c[0] - a[0]).abs().max((c[1] - a[1]).abs()),
            },
            MarkerState {
                members: Some((0, g.markers.len() as u32)),
                ..Default::default()
            },
        ));
    }
}

/// Feeds each frame's detections to the tracker and writes markers, world and probe.
fn track(
    mut frames: MessageReader<MarkerObservations>,
    tracker: Option<ResMut<MarkerTracker>>,
    mut markers: Query<(&Marker, &mut MarkerState)>,
    mut world: ResMut<WorldState>,
    mut probe: ResMut<ProbeState>,
) {
    let Some(mut tracker) = tracker else {
        frames.clear();
        return;
    };
    for frame in frames.read() {
        let detections: BTreeMap<u32, Pose> = frame
            .observations
            .iter()
            .map(|o| (o.id, o.camera_t_marker))
            .collect();
        let tracked = tracker.0.update(&detections, frame.time);
        let by_id: BTreeMap<u32, _> = tracked.markers.iter().map(|m| (m.id, m)).collect();
        let members: BTreeMap<u32, (u32, u32)> = frame
            .observations
            .iter()
            .filter_map(|o| Some((o.id, o.members?)))
            .collect();
        for (marker, mut state) in &mut markers {
            let Some(t) = by_id.get(&marker.id) else {
                continue;
            };
            let new = MarkerState {
                base_t_marker: t.base_t_marker,
                camera_t_marker: t.camera_t_marker,
                status: t.status,
                // A board not seen this frame: none of its markers.
                members: state
                    .members
                    .map(|(_, total)| members.get(&marker.id).copied().unwrap_or((0, total))),
            };
            state.set_if_neq(new);
            match marker.role {
                MarkerRole::Base if t.status == MarkerStatus::Seen => {
                    // B itself: the base marker, or the frame a base board stands for.
                    world.camera_t_base = tracker.0.camera_t_base();
                }
                MarkerRole::Probe => {
                    probe.base_t_probe = t.base_t_marker;
                    probe.status = t.status;
                    // The tracker's tip: in the frame the probe stands for (a probe board's
                    // origin included).
                    probe.tip = tracked.probe_tip;
                }
                _ => {}
            }
        }
        world.base_frozen = tracked.base_frozen;
        world.time = frame.time;
        world.frames += 1;
    }
}

/// Puts the AR camera where the real one is, seen from B.
fn place_camera(world: Res<WorldState>, mut cameras: Query<&mut Transform, With<ArCamera>>) {
    if !world.is_changed() {
        return;
    }
    let Some(c_t_b) = world.camera_t_base else {
        return;
    };
    let t = camera_transform(&c_t_b.inverse());
    for mut tf in &mut cameras {
        tf.set_if_neq(t);
    }
}

/// Moves marker entities to their base-frame poses.
fn place_markers(mut markers: Query<(&MarkerState, &mut Transform), Changed<MarkerState>>) {
    for (state, mut tf) in &mut markers {
        if let Some(p) = state.base_t_marker {
            *tf = transform_from_pose(&p);
        }
    }
}

/// The colour of a marker status: green seen, amber stale, red lost, grey never seen.
pub fn status_color(status: &MarkerStatus) -> Color {
    match status {
        MarkerStatus::Seen => Color::srgb(0.2, 0.9, 0.3),
        MarkerStatus::Stale { .. } => Color::srgb(1.0, 0.7, 0.1),
        MarkerStatus::Lost { .. } => Color::srgb(0.95, 0.2, 0.2),
        MarkerStatus::Unseen => Color::srgb(0.5, 0.5, 0.5),
    }
}

/// Axes and an outline on every marker, coloured by status; the probe tip as a small sphere.
fn draw_markers(
    mut gizmos: Gizmos,
    markers: Query<(&Marker, &MarkerState, &GlobalTransform)>,
    probe: Res<ProbeState>,
) {
    for (m, state, tf) in &markers {
        if state.base_t_marker.is_none() {
            continue;
        }
        let len = (m.size as f32).max(0.03);
        gizmos.axes(*tf, len);
        if state.members.is_some() {
            // A board's frame F is at its corner; its outline is the camera overlay's.
            continue;
        }
        let h = m.size as f32 / 2.0;
        let c = status_color(&state.status);
        let corners = [
            Vec3::new(-h, h, 0.0),
            Vec3::new(h, h, 0.0),
            Vec3::new(h, -h, 0.0),
            Vec3::new(-h, -h, 0.0),
        ]
        .map(|p| tf.transform_point(p));
        gizmos.linestrip(
            [corners[0], corners[1], corners[2], corners[3], corners[0]],
            c,
        );
    }
    if let (Some(tip), Some(p)) = (probe.tip, probe.base_t_probe) {
        let tip = rpar_schedule::convert::vec3(&tip);
        let origin = rpar_schedule::convert::vec3(&p.translation.vector);
        let c = status_color(&probe.status);
        gizmos.line(origin, tip, c);
        gizmos.sphere(Isometry3d::from_translation(tip), 0.01, c);
    }
}
