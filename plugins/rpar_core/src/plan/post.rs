//! Post-processing of a found path, keeping every segment valid: shortcutting (shorter) and
//! validated corner cutting (smoother).

use crate::robot::Joints;
use crate::validity::Validator;

/// Drops repeated waypoints, and waypoints on the straight segment between their neighbours
/// when the validator accepts the merged segment (so every segment of the result passes the
/// validator's own check, not only its pieces).
fn drop_collinear(v: &Validator, path: &[Joints]) -> Vec<Joints> {
    let mut out: Vec<Joints> = Vec::with_capacity(path.len());
    for q in path {
        if out.last().is_some_and(|l| (l - q).norm() < 1e-12) {
            continue;
        }
        if out.len() >= 2 {
            let a = out[out.len() - 2];
            let b = out[out.len() - 1];
            let (u, w) = (b - a, q - b);
            let (nu, nw) = (u.norm(), w.norm());
            if nu > 0.0
                && nw > 0.0
                && (u.dot(&w) / (nu * nw) - 1.0).abs() < 1e-12
                && v.segment_from_valid_ok(&a, q)
            {
                out.pop();
            }
        }
        out.push(*q);
    }
    out
}

/// Greedy shortcutting: from each kept waypoint, jump to the farthest later waypoint that a valid
/// straight segment reaches. The result is never longer and every segment is checked.
pub fn shortcut(v: &Validator, path: &[Joints]) -> Vec<Joints> {
    let p = drop_collinear(v, path);
    if p.len() <= 2 {
        return p;
    }
    let mut out = vec![p[0]];
    let mut i = 0;
    while i < p.len() - 1 {
        let mut next = i + 1;
        for j in (i + 2..p.len()).rev() {
            if v.segment_from_valid_ok(&p[i], &p[j]) {
                next = j;
                break;
            }
        }
        out.push(p[next]);
        i = next;
    }
    drop_collinear(v, &out)
}

/// Corner cutting (Chaikin): each interior corner `p` between `a` and `b` is replaced by
/// `p + f·(a − p)` and `p + f·(b − p)`. Every segment of the result is checked with the
/// validator's own segment check; a corner whose cut makes a segment fail keeps its original
/// point. Repeated `rounds` times; never longer.
pub fn smooth(v: &Validator, path: &[Joints], rounds: usize, f: f64) -> Vec<Joints> {
    let mut p = drop_collinear(v, path);
    let f = f.clamp(0.05, 0.45);
    for _ in 0..rounds {
        if p.len() <= 2 {
            break;
        }
        let mut cut = vec![true; p.len()];
        cut[0] = false;
        cut[p.len() - 1] = false;
        loop {
            // The candidate path and, for every point, the corner that produced it.
            let mut out: Vec<(Joints, Option<usize>)> = vec![(p[0], None)];
            for i in 1..p.len() - 1 {
                let (a, c, b) = (p[i - 1], p[i], p[i + 1]);
                if cut[i] {
                    out.push((c + (a - c) * f, Some(i)));
                    out.push((c + (b - c) * f, Some(i)));
                } else {
                    out.push((c, None));
                }
            }
            out.push((p[p.len() - 1], None));
            let mut reverted = false;
            for w in out.windows(2) {
                if w[0].1.is_none() && w[1].1.is_none() {
                    continue; // an original, already valid segment
                }
                if v.check(&w[0].0).is_err() || !v.segment_from_valid_ok(&w[0].0, &w[1].0) {
                    for c in [w[0].1, w[1].1].into_iter().flatten() {
                        cut[c] = false;
                    }
                    reverted = true;
                }
            }
            if !reverted {
                p = drop_collinear(v, &out.into_iter().map(|(q, _)| q).collect::<Vec<_>>());
                break;
            }
        }
    }
    p
}

/// What [`refine`] trades: the path's gravity effort (the paper's cost) and its cycle time,
/// each relative to the path it starts from, so that neither unit dominates.
pub(super) fn refine_cost(
    robot: &crate::robot::RobotModel,
    path: &[Joints],
    speed: f64,
    e0: f64,
    t0: f64,
) -> f64 {
    let e = crate::dynamics::path_effort(robot, path).effort;
    let t = super::timing::path_duration(robot, path, speed);
    e / e0 + t / t0
}

/// Moves the interior waypoints of a shortcut path to lower its effort and cycle time
/// (`E/E₀ + T/T₀`), keeping its ends and every segment valid by the validator's own check. A
/// waypoint moved onto its neighbour is dropped (a stop of no length would take no time, which
/// no robot program can say), so the count never grows.
///
/// Shortcutting keeps the fewest waypoints but leaves them where the search happened to put
/// them; a coarser search puts them on a coarser lattice. This is a pattern search: each interior
/// waypoint's joints are nudged by `±step`, a nudge is kept when it lowers the cost and both of
/// the waypoint's segments stay valid, and the step halves from 8° to 0.5° when nothing is
/// gained. `max_moves` bounds the segment checks it may spend.
pub fn refine(v: &Validator, path: &[Joints], speed: f64, max_moves: usize) -> Vec<Joints> {
    let robot = v.robot();
    let mut p = path.to_vec();
    if p.len() <= 2 {
        return p;
    }
    let e0 = crate::dynamics::path_effort(robot, &p).effort.max(1e-9);
    let t0 = super::timing::path_duration(robot, &p, speed).max(1e-9);
    let mut cost = refine_cost(robot, &p, speed, e0, t0);
    let mut spent = 0;
    let mut step = 8f64.to_radians();
    while step >= 0.5f64.to_radians() - 1e-12 {
        let mut gained = false;
        for i in 1..p.len() - 1 {
            for j in 0..p[i].len() {
                for sign in [1.0, -1.0] {
                    if spent >= max_moves {
                        return without_repeats(p);
                    }
                    let mut trial = p.clone();
                    trial[i][j] += sign * step;
                    let c = refine_cost(robot, &trial, speed, e0, t0);
                    if c >= cost - 1e-9 {
                        continue;
                    }
                    spent += 1;
                    let q = trial[i];
                    if v.check(&q).is_ok()
                        && v.segment_from_valid_ok(&p[i - 1], &q)
                        && v.segment_from_valid_ok(&q, &p[i + 1])
                    {
                        p = trial;
                        cost = c;
                        gained = true;
                        break;
                    }
                }
            }
        }
        if !gained {
            step *= 0.5;
        }
    }
    without_repeats(p)
}

/// The path without interior waypoints equal to the one before; its ends as they were.
fn without_repeats(p: Vec<Joints>) -> Vec<Joints> {
    let (Some(&first), Some(&last)) = (p.first(), p.last()) else {
        return p;
    };
    let mut out: Vec<Joints> = vec![first];
    for q in &p[1..p.len() - 1] {
        if out.last().is_some_and(|l| (q - l).norm() > 1e-12) {
            out.push(*q);
        }
    }
    if out.len() > 1 && out.last().is_some_and(|l| (last - l).norm() <= 1e-12) {
        out.pop();
    }
    out.push(last);
    out
}
