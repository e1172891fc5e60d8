//! Time parameterisation of a joint-space path under per-joint velocity and acceleration limits
//! (the paper plans the geometric path first, then velocities and accelerations).
//!
//! Every segment is a synchronised straight-line move: all joints start and stop together and
//! follow a trapezoidal (or triangular) speed profile `s(t)` whose peak speed and acceleration are
//! the largest that keep every joint within `vmax_j` and `amax_j`. The robot comes to rest at each
//! waypoint, so the executed path is exactly the validated one — as a controller runs a program
//! of fine points.

use serde::Serialize;

use crate::robot::{Joints, RobotModel};

/// A sampled trajectory.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TimedPath {
    /// Sample times (s), from 0.
    pub t: Vec<f64>,
    /// Configurations at those times (rad).
    pub q: Vec<Joints>,
    /// Start time of each waypoint (s).
    pub waypoint_times: Vec<f64>,
    /// Total duration (s).
    pub duration: f64,
}

/// One segment's profile: duration of the speed ramp and of the whole move, peak speed and
/// acceleration of `s ∈ [0, 1]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Profile {
    /// Duration of each speed ramp (s).
    pub ramp: f64,
    /// Duration of the whole move (s).
    pub total: f64,
    /// Peak `ds/dt` (1/s).
    pub v: f64,
    /// `|d²s/dt²|` on the ramps (1/s²).
    pub a: f64,
}

impl Profile {
    /// The profile of the move `dq` that takes exactly `dt` seconds: the fastest profile under
    /// the robot's limits slowed by `k = fastest / dt` (speeds `·k`, accelerations `·k²`), which
    /// is what [`time_parameterise`] runs at the speed scale `k`. This is the segment a
    /// program's fine-point move runs, recovered from its times.
    pub fn for_duration(robot: &RobotModel, dq: &Joints, dt: f64) -> Profile {
        let fastest = profile(dq, &robot.vmax(), &robot.amax());
        if fastest.total <= 0.0 || dt.is_nan() || dt <= 0.0 {
            return fastest;
        }
        let k = fastest.total / dt;
        Profile {
            ramp: fastest.ramp / k,
            total: dt,
            v: fastest.v * k,
            a: fastest.a * k * k,
        }
    }

    /// `(s, ds/dt, d²s/dt²)` at `t` seconds into the move.
    pub fn at(&self, t: f64) -> (f64, f64, f64) {
        if self.total <= 0.0 {
            return (1.0, 0.0, 0.0);
        }
        let t = t.clamp(0.0, self.total);
        if t < self.ramp {
            (s_at(self, t), self.a * t, self.a)
        } else if t <= self.total - self.ramp {
            (s_at(self, t), self.v, 0.0)
        } else {
            (s_at(self, t), self.a * (self.total - t), -self.a)
        }
    }
}

fn profile(dq: &Joints, vmax: &Joints, amax: &Joints) -> Profile {
    // Scalar limits on ds/dt and d²s/dt² from every joint.
    let mut vs = f64::INFINITY;
    let mut as_ = f64::INFINITY;
    for j in 0..dq.len() {
        let d = dq[j].abs();
        if d > 0.0 {
            vs = vs.min(vmax[j] / d);
            as_ = as_.min(amax[j] / d);
        }
    }
    if !vs.is_finite() {
        return Profile {
            ramp: 0.0,
            total: 0.0,
            v: 0.0,
            a: 0.0,
        };
    }
    // Triangle if the peak speed is not reached before half way.
    if vs * vs / as_ >= 1.0 {
        let ramp = (1.0 / as_).sqrt();
        Profile {
            ramp,
            total: 2.0 * ramp,
            v: as_ * ramp,
            a: as_,
        }
    } else {
        let ramp = vs / as_;
        Profile {
            ramp,
            total: ramp + 1.0 / vs,
            v: vs,
            a: as_,
        }
    }
}

fn s_at(p: &Profile, t: f64) -> f64 {
    if p.total <= 0.0 {
        return 1.0;
    }
    let t = t.clamp(0.0, p.total);
    if t < p.ramp {
        0.5 * p.a * t * t
    } else if t <= p.total - p.ramp {
        0.5 * p.a * p.ramp * p.ramp + p.v * (t - p.ramp)
    } else {
        let r = p.total - t;
        1.0 - 0.5 * p.a * r * r
    }
}

/// The robot's velocity and acceleration limits at the speed scale `speed`: `speed` scales
/// the velocity limits and `speed²` the acceleration limits (1 = full).
fn scaled_limits(robot: &RobotModel, speed: f64) -> (Joints, Joints) {
    let scale = speed.clamp(1e-3, 1.0);
    (robot.vmax() * scale, robot.amax() * scale * scale)
}

/// The duration of [`time_parameterise`]'s path without sampling it (s).
pub fn path_duration(robot: &RobotModel, waypoints: &[Joints], speed: f64) -> f64 {
    let (vmax, amax) = scaled_limits(robot, speed);
    waypoints
        .windows(2)
        .map(|w| profile(&(w[1] - w[0]), &vmax, &amax).total)
        .sum()
}

/// A lower bound on the duration of any path of [`time_parameterise`]'s kind from `a` to `b`
/// (s), however many waypoints it has: the slowest joint's own rest-to-rest time for its
/// distance `|b_j − a_j|`, at its own limits scaled by `speed` as [`path_duration`] scales them.
///
/// Why it bounds every path: each segment takes at least each joint's own time for the
/// distance that joint covers in it, and a joint's own time `T(d)` (`2√(d/a)`, or `d/v + v/a`
/// once the peak speed is reached) is concave with `T(0) = 0`, so the segments' times add up to
/// at least `T` of the whole distance, which is at least `|b_j − a_j|`. A synchronised straight
/// move can be slower than this bound: its joints share one speed profile.
pub fn min_duration(robot: &RobotModel, a: &Joints, b: &Joints, speed: f64) -> f64 {
    let (vmax, amax) = scaled_limits(robot, speed);
    (0..a.len())
        .map(|j| {
            // Joint j's own move: the others still, so the profile is its own limits'.
            let mut own = Joints::zeros(a.len());
            own[j] = b[j] - a[j];
            profile(&own, &vmax, &amax).total
        })
        .fold(0.0, f64::max)
}

/// Times `waypoints` under the robot's limits, sampled every `dt` seconds (plus each waypoint).
/// `speed` scales the velocity limits and `speed²` the acceleration limits (1 = full).
pub fn time_parameterise(
    robot: &RobotModel,
    waypoints: &[Joints],
    dt: f64,
    speed: f64,
) -> TimedPath {
    let (vmax, amax) = scaled_limits(robot, speed);
    let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.01 };
    let mut out = TimedPath {
        t: Vec::new(),
        q: Vec::new(),
        waypoint_times: Vec::new(),
        duration: 0.0,
    };
    let Some(first) = waypoints.first() else {
        return out;
    };
    out.t.push(0.0);
    out.q.push(*first);
    out.waypoint_times.push(0.0);
    let mut t0 = 0.0;
    for w in waypoints.windows(2) {
        let dq = w[1] - w[0];
        let p = profile(&dq, &vmax, &amax);
        let n = (p.total / dt).ceil() as usize;
        for i in 1..=n {
            let t = (i as f64 * dt).min(p.total);
            out.t.push(t0 + t);
            out.q.push(w[0] + dq * s_at(&p, t));
        }
        t0 += p.total;
        if let Some(last) = out.q.last_mut() {
            *last = w[1];
        }
        if let Some(last) = out.t.last_mut() {
            *last = t0;
        }
        out.waypoint_times.push(t0);
    }
    out.duration = t0;
    out
}
