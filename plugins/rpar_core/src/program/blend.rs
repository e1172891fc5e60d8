//! Where a program may blend: the radius at each waypoint inside which the controller may cut
//! the corner, zero where the robot must stop or where a cut corner would leave the CFV.
//!
//! A controller blends a joint move into the next from where the tool comes within `r` of the
//! waypoint (URScript's `r`, RAPID's zone) to where it leaves that distance on the next move.
//! Here the blend is the joint-space parabola from that entry configuration through the
//! waypoint's to the exit configuration (the convex combination of the two moves that the
//! controllers' joint blends follow closely); it and its chord must pass the same segment check
//! as the planned path. The radius starts at the smaller of `max_radius` and half of each
//! neighbouring move's tool travel (so that neighbouring blends never overlap) and is halved
//! until the check passes or the radius is below [`MIN_RADIUS`]; only then is the waypoint a fine
//! point (the CFV forces it).

use crate::robot::Joints;
use crate::validity::Validator;

/// Pieces of the checked parabola.
const PIECES: usize = 8;

/// Blend radii below this (m) are fine points.
pub const MIN_RADIUS: f64 = 5e-4;

/// The configuration on the move from `q` towards `to` where the tool is `r` from its position
/// at `q` (bisection on the move's fraction; the tool ends farther than `r`).
fn at_distance(v: &Validator, q: &Joints, to: &Joints, r: f64) -> Joints {
    let robot = v.robot();
    let p = robot.fk(q).translation.vector;
    let dq = to - q;
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        let d = (robot.fk(&(q + dq * mid)).translation.vector - p).norm();
        if d < r {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    q + dq * hi
}

/// Whether the blend of radius `r` at waypoint `i` stays valid.
fn blend_valid(v: &Validator, w: &[Joints], i: usize, r: f64) -> bool {
    let a = at_distance(v, &w[i], &w[i - 1], r);
    let b = at_distance(v, &w[i], &w[i + 1], r);
    let c = w[i];
    let curve = |u: f64| a * ((1.0 - u) * (1.0 - u)) + c * (2.0 * u * (1.0 - u)) + b * (u * u);
    v.check_segment(&a, &b).is_ok()
        && (0..PIECES).all(|k| {
            let u0 = k as f64 / PIECES as f64;
            let u1 = (k + 1) as f64 / PIECES as f64;
            v.check_segment(&curve(u0), &curve(u1)).is_ok()
        })
}

/// The blend radius (m) of every waypoint of `waypoints`: zero at the first, the last, every
/// index in `stops`, and wherever no radius down to [`MIN_RADIUS`] keeps the cut corner inside
/// the validator's CFV.
pub fn blend_radii(
    v: &Validator,
    waypoints: &[Joints],
    stops: &[usize],
    max_radius: f64,
) -> Vec<f64> {
    let n = waypoints.len();
    let robot = v.robot();
    let tool: Vec<_> = waypoints
        .iter()
        .map(|q| robot.fk(q).translation.vector)
        .collect();
    (0..n)
        .map(|i| {
            if i == 0
                || i + 1 >= n
                || stops.contains(&i)
                || max_radius.is_nan()
                || max_radius <= 0.0
            {
                return 0.0;
            }
            let travel = (tool[i] - tool[i - 1])
                .norm()
                .min((tool[i + 1] - tool[i]).norm());
            // Halved until it fits or is below MIN_RADIUS: a corner is a fine point only where
            // the CFV forces it.
            let mut r = max_radius.min(0.5 * travel);
            while r >= MIN_RADIUS {
                if blend_valid(v, waypoints, i, r) {
                    return r;
                }
                r *= 0.5;
            }
            0.0
        })
        .collect()
}

/// The largest blend radius `rpar run` and the window's Export give a program (m).
pub const DEFAULT_MAX_BLEND: f64 = 0.02;
