//! The Class II workflow in the window (§4): recording demonstrations from the probe tip while
//! the probe's record action is on (Space in the demonstrate step), each finished trace accepted or
//! rejected ([`DemoCommand`]); picking polyline points ([`PolylineCommand`]); learning, setting
//! the start orientation from the probe and following ([`CurveCommand`]); and drawing it all:
//! the traces, the learned curve with its ±2σ band, the start frame with the cone of the tool
//! axis (Fig. 13), the frames along the curve, and a failure at its place on the curve.

use bevy::prelude::*;
use bevy::state::state_scoped::DespawnOnExit;
use nalgebra::Vector3;
use rpar_core::curve::{Demo, LearnSettings};
use rpar_core::follow::{
    FollowError, FollowFailure, FollowSettings, default_curve_t_tool, rotation_minimising_frames,
    start_frame, tangents,
};
use rpar_core::pose::Pose;
use rpar_markers::{ProbeAction, ProbeState, Record};
use rpar_robot::{PlaybackCommand, Robot, Trajectory};
use rpar_schedule::convert::vec3;
use rpar_schedule::{CancelJob, Fact, JobProgress, Notice, Step};

use crate::{
    CurveFailed, FollowJob, FollowRequest, FollowedPath, LearnJob, LearnRequest, LearnedPath,
};

/// A trace being recorded or waiting to be accepted or rejected; it lives only in the
/// demonstrate step.
#[derive(Component, Debug, Clone, Default)]
pub struct DemoTrace {
    /// Tip positions (base frame).
    pub points: Vec<Vector3<f64>>,
    /// Still recording.
    pub recording: bool,
}

/// The accepted demonstrations and the picked polyline.
#[derive(Resource, Debug, Clone, Default)]
pub struct Demonstrations {
    /// Accepted traces.
    pub demos: Vec<Demo>,
    /// Polyline points picked along the curve, start to end.
    pub polyline: Vec<Vector3<f64>>,
    /// The last outcome (Ok: done; Err: refused).
    pub message: Option<Notice>,
    next_id: u32,
}

impl Demonstrations {
    /// Adds an accepted demonstration.
    pub fn push(&mut self, points: Vec<Vector3<f64>>) {
        self.next_id += 1;
        self.demos.push(Demo {
            id: self.next_id,
            points,
        });
    }
}

/// Accept or reject the finished trace, or edit the accepted ones.
#[derive(Message, Debug, Clone, Copy, PartialEq, Eq)]
pub enum DemoCommand {
    /// Keep the finished trace.
    Accept,
    /// Drop the finished trace.
    Reject,
    /// Drop an accepted demonstration.
    Remove(usize),
    /// Drop every accepted demonstration and the polyline.
    Clear,
}

/// Edit the polyline.
#[derive(Message, Debug, Clone, Copy, PartialEq)]
pub enum PolylineCommand {
    /// Add a point at the end.
    Add(Vector3<f64>),
    /// Remove the last point.
    Undo,
    /// Remove every point.
    Clear,
}

/// Learn, orient, follow.
#[derive(Message, Debug, Clone, Copy, PartialEq, Eq)]
pub enum CurveCommand {
    /// Learn a curve from the accepted demonstrations (replacing the current one).
    Learn,
    /// Set the start orientation from the probe tip now.
    SetOrientation,
    /// Follow the current curve.
    Follow,
    /// Cancel the running learn or follow job.
    Cancel,
}

/// Use these learner and follower settings (the panels' edits).
#[derive(Message, Debug, Clone)]
pub struct SetCurveSettings(pub CurveSettings);

/// Replace the Class II work: demonstrations, polyline, settings and start orientation (a scene
/// or a saved session being opened); optionally learn the curve again, and follow it.
#[derive(Message, Debug, Clone)]
pub struct RestoreCurves {
    /// Accepted demonstrations.
    pub demos: Vec<Demo>,
    /// Polyline picked along the curve.
    pub polyline: Vec<Vector3<f64>>,
    /// Learner and follower settings.
    pub settings: CurveSettings,
    /// The probe tip of the start frame, if it was set.
    pub orientation: Option<Vector3<f64>>,
    /// Learn the curve from the demonstrations now.
    pub learn: bool,
    /// Then follow it (needs the orientation).
    pub follow: bool,
}

/// Learner and follower settings the panels edit.
#[derive(Resource, Debug, Clone, PartialEq)]
pub struct CurveSettings {
    /// The learner.
    pub learn: LearnSettings,
    /// Sample spacing along the curve (m).
    pub spacing: f64,
    /// The follower.
    pub follow: FollowSettings,
    /// `curve_T_tool`; `None` uses the robot's default.
    pub curve_t_tool: Option<Pose>,
}

impl Default for CurveSettings {
    fn default() -> Self {
        Self {
            learn: LearnSettings::default(),
            spacing: 0.005,
            follow: FollowSettings::default(),
            curve_t_tool: None,
        }
    }
}

/// The curve being worked on: its entity, and the probe tip that set its start frame.
#[derive(Resource, Debug, Clone, Copy, Default, PartialEq)]
pub struct CurrentCurve {
    /// The curve entity.
    pub entity: Option<Entity>,
    /// The probe tip of the start frame (base frame).
    pub orientation: Option<Vector3<f64>>,
}

/// One row of the learner's live history.
#[derive(Debug, Clone, PartialEq)]
pub struct HistoryRow {
    /// Phase (`evidence`, `reparameterise`).
    pub phase: String,
    /// Iteration within it.
    pub iteration: usize,
    /// Sum of squared errors (m²).
    pub sse: f64,
    /// α, β, γ.
    pub alpha: f64,
    /// β.
    pub beta: f64,
    /// γ, the well-determined parameters.
    pub gamma: f64,
}

/// The learner's progress, one row per evidence cycle and re-parameterisation.
#[derive(Component, Debug, Clone, Default)]
pub struct LearnHistory(pub Vec<HistoryRow>);

/// The learned curve resampled for drawing and following.
#[derive(Component, Debug, Clone)]
pub struct CurveGeometry {
    /// Points evenly spaced in arc length.
    pub points: Vec<Vector3<f64>>,
    /// Unit tangents.
    pub tangents: Vec<Vector3<f64>>,
    /// σ per axis.
    pub sd: Vec<Vector3<f64>>,
}

/// Appends the tip to the open trace (every 1 mm of motion) while recording; a new recording
/// replaces a finished trace that was neither accepted nor rejected.
pub(crate) fn record(
    mut commands: Commands,
    recording: Res<ProbeAction<Record>>,
    probe: Res<ProbeState>,
    mut traces: Query<(Entity, &mut DemoTrace)>,
) {
    let tip = probe.tip.filter(|_| probe.live());
    let open = traces.iter_mut().find(|(_, t)| t.recording);
    match (recording.active, tip, open) {
        (true, Some(tip), Some((_, mut t)))
            if t.points.last().is_none_or(|p| (p - tip).norm() >= 1e-3) =>
        {
            t.points.push(tip);
        }
        (true, Some(tip), None) => {
            for (e, _) in &traces {
                commands.entity(e).despawn();
            }
            commands.spawn((
                Name::new("demonstration trace"),
                DemoTrace {
                    points: vec![tip],
                    recording: true,
                },
                DespawnOnExit(Step::Demonstrate),
            ));
        }
        (false, _, Some((_, mut t))) => t.recording = false,
        _ => {}
    }
}

/// Fewest points a trace needs to be accepted.
pub const MIN_TRACE_POINTS: usize = 10;

pub(crate) fn demo_commands(
    mut commands: Commands,
    mut requests: MessageReader<DemoCommand>,
    mut polyline: MessageReader<PolylineCommand>,
    mut demos: ResMut<Demonstrations>,
    traces: Query<(Entity, &DemoTrace)>,
) {
    for req in requests.read() {
        let finished = traces.iter().find(|(_, t)| !t.recording);
        demos.message = Some(match (req, finished) {
            (DemoCommand::Accept, Some((e, t))) => {
                commands.entity(e).despawn();
                if t.points.len() < MIN_TRACE_POINTS {
                    Notice::Failed(format!(
                        "the trace has {} points; a demonstration needs {MIN_TRACE_POINTS} (move the probe along the curve while recording)",
                        t.points.len()
                    ))
                } else {
                    let n = t.points.len();
                    demos.push(t.points.clone());
                    Notice::Done(format!(
                        "demonstration {} accepted ({n} points)",
                        demos.demos.len()
                    ))
                }
            }
            (DemoCommand::Reject, Some((e, _))) => {
                commands.entity(e).despawn();
                Notice::Done("trace rejected".into())
            }
            (DemoCommand::Accept | DemoCommand::Reject, None) => {
                Notice::Failed("there is no finished trace: hold Space and trace the curve".into())
            }
            (DemoCommand::Remove(i), _) => {
                if *i < demos.demos.len() {
                    demos.demos.remove(*i);
                    Notice::Done(format!("demonstration {} removed", i + 1))
                } else {
                    Notice::Failed(format!("there is no demonstration {}", i + 1))
                }
            }
            (DemoCommand::Clear, _) => {
                demos.demos.clear();
                demos.polyline.clear();
                Notice::Done("demonstrations cleared".into())
            }
        });
    }
    for req in polyline.read() {
        match req {
            PolylineCommand::Add(p) => demos.polyline.push(*p),
            PolylineCommand::Undo => {
                demos.polyline.pop();
            }
            PolylineCommand::Clear => demos.polyline.clear(),
        }
    }
}

pub(crate) fn curve_commands(
    mut commands: Commands,
    mut requests: MessageReader<CurveCommand>,
    mut demos: ResMut<Demonstrations>,
    settings: Res<CurveSettings>,
    mut current: ResMut<CurrentCurve>,
    probe: Res<ProbeState>,
    curves: Query<(Option<&CurveGeometry>, Has<LearnJob>, Has<FollowJob>)>,
    robots: Query<&Robot>,
) {
    for req in requests.read() {
        let state = current.entity.and_then(|e| curves.get(e).ok());
        let refuse = |demos: &mut Demonstrations, why: &str| {
            demos.message = Some(Notice::Failed(why.to_string()));
        };
        match req {
            CurveCommand::Learn => {
                if demos.demos.len() < 2 {
                    refuse(&mut demos, "accept at least two demonstrations first");
                    continue;
                }
                if let Some(old) = current.entity.take() {
                    commands.entity(old).try_despawn();
                }
                current.entity = Some(commands.spawn(curve_to_learn(&demos, &settings)).id());
            }
            CurveCommand::SetOrientation => {
                let Some(Some(geometry)) = state.map(|s| s.0) else {
                    refuse(&mut demos, "learn the curve first");
                    continue;
                };
                let Some(tip) = probe.tip.filter(|_| probe.live()) else {
                    refuse(&mut demos, "the probe is not seen");
                    continue;
                };
                if start_frame(&geometry.points[0], &geometry.tangents[0], &tip).is_none() {
                    refuse(
                        &mut demos,
                        "the probe tip is on the curve's axis: move it sideways to set X",
                    );
                    continue;
                }
                current.orientation = Some(tip);
                demos.message = Some(Notice::Done("start orientation set".into()));
            }
            CurveCommand::Follow => {
                let (Some(e), Some(tip)) = (current.entity, current.orientation) else {
                    refuse(&mut demos, "set the start orientation first");
                    continue;
                };
                let Some(robot) = robots.iter().next() else {
                    refuse(&mut demos, "there is no robot");
                    continue;
                };
                commands
                    .entity(e)
                    .remove::<(FollowedPath, CurveFailed, Trajectory, FollowJob)>()
                    .insert(FollowRequest::from_settings(tip, &settings, &robot.model));
            }
            CurveCommand::Cancel => {
                if let (Some(e), Some((_, learning, following))) = (current.entity, state)
                    && (learning || following)
                {
                    commands.trigger(CancelJob { entity: e });
                }
            }
        }
    }
}

/// Keeps the learner's history and the resampled geometry of finished curves.
pub(crate) fn curve_bookkeeping(
    mut commands: Commands,
    settings: Res<CurveSettings>,
    mut running: Query<
        (&JobProgress, &mut LearnHistory),
        (Changed<JobProgress>, Without<LearnedPath>),
    >,
    mut learned: Query<(Entity, &LearnedPath, Option<&mut LearnHistory>), Without<CurveGeometry>>,
) {
    for (p, mut h) in &mut running {
        // The follower's roll search shares the entity; only the learner's phases are kept.
        if !matches!(p.phase.as_str(), "evidence" | "reparameterise") {
            continue;
        }
        let value = |k: &str| p.values.iter().find(|(n, _)| *n == k).map_or(0.0, |v| v.1);
        let row = HistoryRow {
            phase: p.phase.clone(),
            iteration: p.iteration,
            sse: p.best,
            alpha: value("alpha"),
            beta: value("beta"),
            gamma: value("gamma"),
        };
        if h.0
            .last()
            .is_none_or(|l| l.phase != row.phase || l.iteration != row.iteration)
        {
            h.0.push(row);
        }
    }
    for (e, l, history) in &mut learned {
        // The report's re-parameterisation rows replace the live ones (the live view samples
        // the job once a frame and can miss iterations).
        if let Some(mut h) = history {
            h.0.retain(|r| r.phase == "evidence");
            h.0.extend(l.report.iterations.iter().map(|it| HistoryRow {
                phase: "reparameterise".into(),
                iteration: it.iteration,
                sse: it.sse,
                alpha: it.evidence.alpha,
                beta: it.evidence.beta,
                gamma: it.evidence.gamma,
            }));
        }
        let samples = l.curve.resample_arc_length(settings.spacing);
        let points: Vec<Vector3<f64>> = samples.iter().map(|s| s.p).collect();
        commands.entity(e).insert(CurveGeometry {
            tangents: tangents(&points),
            sd: samples.iter().map(|s| s.sd).collect(),
            points,
        });
    }
}

pub(crate) fn curve_facts(
    demos: Res<Demonstrations>,
    current: Res<CurrentCurve>,
    curves: Query<(
        Has<LearnedPath>,
        Has<FollowedPath>,
        Has<LearnJob>,
        Has<FollowJob>,
    )>,
    mut last: Local<Option<Fact>>,
    mut out: MessageWriter<Fact>,
) {
    let (learned, followed, l, f) = current
        .entity
        .and_then(|e| curves.get(e).ok())
        .unwrap_or_default();
    let fact = Fact::Curve {
        demos: demos.demos.len(),
        learned,
        oriented: current.orientation.is_some(),
        followed,
        curving: l || f,
    };
    if *last != Some(fact) {
        *last = Some(fact);
        out.write(fact);
    }
}

/// The first failure of a follow: from the rolls that failed before the one that worked, or
/// from a follow that found no roll.
pub fn first_failure(
    followed: Option<&FollowedPath>,
    failed: Option<&CurveFailed>,
) -> Option<(FollowFailure, f64, Option<f64>)> {
    if let Some(f) = followed {
        let a = f.outcome.attempts.iter().find(|a| a.failure.is_some())?;
        return Some((a.failure.clone()?, a.roll, Some(f.outcome.roll)));
    }
    if let Some(CurveFailed::Follow(FollowError::NoRoll { attempts })) = failed {
        let a = attempts.iter().find(|a| a.failure.is_some())?;
        return Some((a.failure.clone()?, a.roll, None));
    }
    None
}

const DEMO_COLORS: [(f32, f32, f32); 6] = [
    (0.95, 0.55, 0.15),
    (0.25, 0.8, 0.95),
    (0.85, 0.35, 0.9),
    (0.55, 0.9, 0.3),
    (0.95, 0.85, 0.2),
    (0.9, 0.4, 0.45),
];

/// Traces, polyline, learned curve with its band, start frame and cone, frames, failure.
#[allow(clippy::too_many_arguments)]
pub(crate) fn draw_curves(
    mut gizmos: Gizmos,
    demos: Res<Demonstrations>,
    traces: Query<&DemoTrace>,
    current: Res<CurrentCurve>,
    settings: Res<CurveSettings>,
    step: Option<Res<State<Step>>>,
    probe: Res<ProbeState>,
    curves: Query<(
        Option<&CurveGeometry>,
        Option<&FollowedPath>,
        Option<&CurveFailed>,
    )>,
    robots: Query<&Robot>,
) {
    for (i, d) in demos.demos.iter().enumerate() {
        let (r, g, b) = DEMO_COLORS[i % DEMO_COLORS.len()];
        gizmos.linestrip(d.points.iter().map(vec3), Color::srgba(r, g, b, 0.8));
    }
    for t in &traces {
        let c = if t.recording {
            Color::srgb(1.0, 1.0, 1.0)
        } else {
            Color::srgb(1.0, 0.95, 0.3)
        };
        gizmos.linestrip(t.points.iter().map(vec3), c);
    }
    for p in &demos.polyline {
        gizmos.sphere(
            Isometry3d::from_translation(vec3(p)),
            0.006,
            Color::srgb(1.0, 0.2, 0.8),
        );
    }
    gizmos.linestrip(
        demos.polyline.iter().map(vec3),
        Color::srgba(1.0, 0.2, 0.8, 0.7),
    );
    let Some((Some(geo), followed, failed)) = current.entity.and_then(|e| curves.get(e).ok())
    else {
        return;
    };
    let n = geo.points.len();
    if n < 2 {
        return;
    }
    gizmos.linestrip(geo.points.iter().map(vec3), Color::srgb(0.2, 1.0, 0.4));
    // The ±2σ band: a circle in the normal plane every few samples.
    let every = (n / 30).max(1);
    for i in (0..n).step_by(every) {
        let r = 2.0 * geo.sd[i].norm() as f32;
        if r > 1e-5 {
            let rot = Quat::from_rotation_arc(Vec3::Z, vec3(&geo.tangents[i]));
            gizmos.circle(
                Isometry3d::new(vec3(&geo.points[i]), rot),
                r.max(0.001),
                Color::srgba(0.2, 1.0, 0.4, 0.5),
            );
        }
    }
    let in_orient = step
        .as_ref()
        .is_some_and(|s| matches!(s.get(), Step::SetOrientation | Step::FollowCurve));
    let tip = current
        .orientation
        .or_else(|| probe.tip.filter(|_| in_orient && probe.live()));
    if let Some(tip) = tip
        && let Some(first) = start_frame(&geo.points[0], &geo.tangents[0], &tip)
    {
        let frames: Vec<nalgebra::Matrix3<f64>> = match followed {
            Some(f) => f.outcome.frames.iter().map(|f| f.r).collect(),
            None => rotation_minimising_frames(&geo.points, &geo.tangents, &first),
        };
        let p0 = vec3(&geo.points[0]);
        // The projection of the tip onto the normal plane, as in Fig. 13.
        gizmos.line(p0, vec3(&tip), Color::srgba(1.0, 1.0, 1.0, 0.5));
        let step_frames = (n / 12).max(1);
        for (i, r) in frames.iter().enumerate() {
            let len = if i == 0 { 0.05 } else { 0.025 };
            if i % step_frames != 0 && i != 0 {
                continue;
            }
            let p = vec3(&geo.points[i.min(n - 1)]);
            for (k, c) in [
                Color::srgb(1.0, 0.2, 0.2),
                Color::srgb(0.2, 1.0, 0.2),
                Color::srgb(0.3, 0.5, 1.0),
            ]
            .into_iter()
            .enumerate()
            {
                gizmos.line(p, p + vec3(&r.column(k).into_owned()) * len, c);
            }
        }
        // The cone of the tool's principal axis at the start.
        if let Some(robot) = robots.iter().next() {
            let curve_t_tool = settings
                .curve_t_tool
                .unwrap_or_else(|| default_curve_t_tool(&robot.model));
            let r0 = frames.first().copied().unwrap_or(first);
            let axis = vec3(&(r0 * (curve_t_tool.rotation * Vector3::z())));
            draw_cone(
                &mut gizmos,
                p0,
                axis,
                0.06,
                0.015,
                Color::srgb(1.0, 0.85, 0.1),
            );
        }
    }
    if let Some((fail, _, _)) = first_failure(followed, failed) {
        let p = vec3(&fail.point);
        let c = Color::srgb(1.0, 0.15, 0.1);
        gizmos.sphere(Isometry3d::from_translation(p), 0.012, c);
        let d = 0.015;
        gizmos.line(p - Vec3::new(d, d, 0.0), p + Vec3::new(d, d, 0.0), c);
        gizmos.line(p - Vec3::new(d, -d, 0.0), p + Vec3::new(d, -d, 0.0), c);
    }
}

/// A cone with its apex at `apex`, opening back against `axis` (the tool comes from there).
fn draw_cone(gizmos: &mut Gizmos, apex: Vec3, axis: Vec3, length: f32, radius: f32, c: Color) {
    let axis = axis.normalize_or_zero();
    if axis == Vec3::ZERO {
        return;
    }
    let base = apex - axis * length;
    let rot = Quat::from_rotation_arc(Vec3::Z, axis);
    gizmos.circle(Isometry3d::new(base, rot), radius, c);
    for k in 0..8 {
        let a = k as f32 * std::f32::consts::TAU / 8.0;
        let off = rot * Vec3::new(a.cos() * radius, a.sin() * radius, 0.0);
        gizmos.line(apex, base + off, c);
    }
    gizmos.line(base - axis * 0.03, apex, c);
}

/// A new follow path is played at once.
pub(crate) fn play_followed(
    current: Res<CurrentCurve>,
    added: Query<Entity, Added<Trajectory>>,
    mut play: MessageWriter<PlaybackCommand>,
) {
    if let Some(e) = current.entity.filter(|e| added.contains(*e)) {
        play.write(PlaybackCommand::Play(e));
    }
}

/// The window's curve entity, asking to learn the accepted demonstrations (and the polyline,
/// when two points or more are picked).
fn curve_to_learn(demos: &Demonstrations, settings: &CurveSettings) -> impl Bundle {
    (
        Name::new("curve"),
        LearnRequest {
            name: "curve".into(),
            demos: demos.demos.clone(),
            polyline: (demos.polyline.len() >= 2).then(|| demos.polyline.clone()),
            settings: settings.learn.clone(),
        },
        LearnHistory::default(),
    )
}

/// Applies [`SetCurveSettings`] and [`RestoreCurves`].
pub(crate) fn restore(
    mut commands: Commands,
    mut set: MessageReader<SetCurveSettings>,
    mut restores: MessageReader<RestoreCurves>,
    mut demos: ResMut<Demonstrations>,
    mut settings: ResMut<CurveSettings>,
    mut current: ResMut<CurrentCurve>,
    robots: Query<&Robot>,
) {
    for s in set.read() {
        *settings = s.0.clone();
    }
    for r in restores.read() {
        let mut d = Demonstrations::default();
        for demo in &r.demos {
            d.push(demo.points.clone());
        }
        d.polyline = r.polyline.clone();
        *demos = d;
        *settings = r.settings.clone();
        if let Some(old) = current.entity.take() {
            commands.entity(old).try_despawn();
        }
        current.orientation = r.orientation;
        if !r.learn {
            continue;
        }
        let mut e = commands.spawn(curve_to_learn(&demos, &settings));
        if r.follow
            && let (Some(tip), Some(robot)) = (r.orientation, robots.iter().next())
        {
            e.insert(FollowRequest::from_settings(tip, &settings, &robot.model));
        }
        current.entity = Some(e.id());
    }
}
