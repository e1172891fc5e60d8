//! Playback of joint paths (§3.1 "simulate"): a [`Trajectory`] component on a path entity (the
//! planner's and the curve follower's results get one), and the app-wide [`Playback`] that
//! plays, pauses, steps, scrubs and changes speed. The robot is posed by interpolating the
//! trajectory at the playback time; the end-effector's trail is drawn as a ghost, brighter up to
//! the current time.

use bevy::prelude::*;
use rpar_core::robot::{Joints, RobotModel};
use rpar_schedule::convert::vec3;

use crate::{JointState, Robot, RobotStatus, ToolTarget};

/// A timed joint path that can be played back, with what its plots need.
#[derive(Component, Debug, Clone)]
pub struct Trajectory {
    /// Its name (task or curve).
    pub name: String,
    /// Sample times (s), increasing from 0.
    pub t: Vec<f64>,
    /// Joints at each sample (rad).
    pub q: Vec<Joints>,
    /// Tool point at each sample (base frame).
    pub tip: Vec<Vec3>,
    /// Gravity torque at each sample (N·m).
    pub torque: Vec<Joints>,
    /// Cumulative effort, `∫|τ_g · dq|` (J), at each sample.
    pub effort: Vec<f64>,
}

impl Trajectory {
    /// A trajectory of `robot` through `q` at times `t`. `None` when empty or mismatched.
    pub fn new(name: &str, robot: &RobotModel, t: &[f64], q: &[Joints]) -> Option<Self> {
        if t.is_empty() || t.len() != q.len() || t.windows(2).any(|w| w[1] < w[0]) {
            return None;
        }
        let tip = q
            .iter()
            .map(|q| vec3(&robot.fk(q).translation.vector))
            .collect();
        let torque: Vec<Joints> = q.iter().map(|q| robot.gravity_torque(q)).collect();
        let effort = rpar_core::dynamics::cumulative_effort(robot, q);
        Some(Self {
            name: name.into(),
            t: t.to_vec(),
            q: q.to_vec(),
            tip,
            torque,
            effort,
        })
    }

    /// Its duration (s).
    pub fn duration(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }

    /// The sample index at or before `time`, and the fraction to the next.
    fn locate(&self, time: f64) -> (usize, f64) {
        let i = self.t.partition_point(|&x| x <= time).saturating_sub(1);
        if i + 1 >= self.t.len() {
            return (self.t.len().saturating_sub(1), 0.0);
        }
        let span = self.t[i + 1] - self.t[i];
        let f = if span > 0.0 {
            ((time - self.t[i]) / span).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (i, f)
    }

    /// Joints at `time`, interpolated linearly between samples.
    pub fn at(&self, time: f64) -> Joints {
        let (i, f) = self.locate(time);
        if f == 0.0 {
            return self.q[i];
        }
        self.q[i] + (self.q[i + 1] - self.q[i]) * f
    }

    /// The sample index nearest `time`.
    pub fn index_at(&self, time: f64) -> usize {
        let (i, f) = self.locate(time);
        if f > 0.5 { i + 1 } else { i }
    }
}

/// The app-wide player.
#[derive(Resource, Debug, Clone)]
pub struct Playback {
    /// The path entity being played (with a [`Trajectory`]).
    pub source: Option<Entity>,
    /// Playback time (s).
    pub time: f64,
    /// Running.
    pub playing: bool,
    /// Speed factor (1 = real time).
    pub speed: f64,
    /// Start again at the end.
    pub looping: bool,
}

impl Default for Playback {
    fn default() -> Self {
        Self {
            source: None,
            time: 0.0,
            playing: false,
            speed: 1.0,
            looping: true,
        }
    }
}

/// Steer the player.
#[derive(Message, Debug, Clone, Copy, PartialEq)]
pub enum PlaybackCommand {
    /// Load this path entity and play it from the start.
    Play(Entity),
    /// Pause.
    Pause,
    /// Resume.
    Resume,
    /// Step by this many samples (signed), paused.
    Step(i32),
    /// Jump to this time (s), paused.
    Seek(f64),
    /// Set the speed factor.
    Speed(f64),
    /// Start again at the end (or stop there).
    Loop(bool),
    /// Unload; the robot stays where it is.
    Stop,
}

/// Leaving a playback step unloads the path (the robot stays where it is); the planner and the
/// curves plugins run it on leaving their playback steps.
pub fn stop_playback(mut play: MessageWriter<PlaybackCommand>) {
    play.write(PlaybackCommand::Stop);
}

/// Applies commands, advances time and poses the robot (in `AppSystems::Robot`, before
/// teaching; the robot's target is cleared while a path is loaded).
pub(crate) fn play(
    time: Res<Time>,
    mut commands: MessageReader<PlaybackCommand>,
    mut playback: ResMut<Playback>,
    paths: Query<&Trajectory>,
    mut robots: Query<(&mut JointState, &mut ToolTarget, &mut RobotStatus), With<Robot>>,
) {
    for c in commands.read() {
        let pb = playback.as_mut();
        match *c {
            PlaybackCommand::Play(e) => {
                pb.source = Some(e);
                pb.time = 0.0;
                pb.playing = true;
            }
            PlaybackCommand::Pause => pb.playing = false,
            PlaybackCommand::Resume => pb.playing = pb.source.is_some(),
            PlaybackCommand::Step(n) => {
                pb.playing = false;
                if let Some(tr) = pb.source.and_then(|e| paths.get(e).ok()) {
                    let i = tr.index_at(pb.time) as i64 + n as i64;
                    pb.time = tr.t[i.clamp(0, tr.t.len() as i64 - 1) as usize];
                }
            }
            PlaybackCommand::Seek(t) => {
                pb.playing = false;
                pb.time = t.max(0.0);
            }
            PlaybackCommand::Speed(s) => pb.speed = s.clamp(0.05, 10.0),
            PlaybackCommand::Loop(on) => pb.looping = on,
            PlaybackCommand::Stop => {
                pb.source = None;
                pb.playing = false;
            }
        }
    }
    let Some(source) = playback.source else {
        return;
    };
    let Ok(tr) = paths.get(source) else {
        playback.source = None;
        playback.playing = false;
        return;
    };
    let duration = tr.duration();
    if playback.playing {
        let dt = time.delta_secs_f64() * playback.speed;
        let mut t = playback.time + dt;
        if t > duration {
            if playback.looping && duration > 0.0 {
                t = 0.0;
            } else {
                t = duration;
                playback.playing = false;
            }
        }
        playback.time = t;
    }
    playback.time = playback.time.clamp(0.0, duration);
    let q = tr.at(playback.time);
    for (mut joints, mut target, mut status) in &mut robots {
        joints.set_if_neq(JointState { q });
        target.set_if_neq(ToolTarget { base_t_tool: None });
        status.set_if_neq(RobotStatus::default());
    }
}

/// The ghost trail of the end-effector: the whole path faint, the part played bright, and the
/// waypoints as small dots.
pub(crate) fn draw_trail(mut gizmos: Gizmos, playback: Res<Playback>, paths: Query<&Trajectory>) {
    let Some(tr) = playback.source.and_then(|e| paths.get(e).ok()) else {
        return;
    };
    let now = tr.index_at(playback.time);
    gizmos.linestrip(tr.tip.iter().copied(), Color::srgba(1.0, 1.0, 1.0, 0.35));
    gizmos.linestrip(
        tr.tip[..=now.min(tr.tip.len() - 1)].iter().copied(),
        Color::srgb(0.3, 1.0, 0.55),
    );
    let every = (tr.tip.len() / 40).max(1);
    for p in tr.tip.iter().step_by(every) {
        gizmos.sphere(
            Isometry3d::from_translation(*p),
            0.004,
            Color::srgba(1.0, 1.0, 1.0, 0.6),
        );
    }
}
