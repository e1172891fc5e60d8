//! Post-processing of a found path, keeping every segment valid: shortcutting (shorter) and
//! validated corner cutting (smoother).

use crate::robot::Joints;
use crate::validity::Validator;

/// Drops waypoints that lie on the straight segment between their neighbours.
fn drop_collinear(path: &[Joints]) -> Vec<Joints> {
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
            if nu > 0.0 && nw > 0.0 && (u.dot(&w) / (nu * nw) - 1.0).abs() < 1e-12 {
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
    let p = drop_collinear(path);
    if p.len() <= 2 {
        return p;
    }
    let mut out = vec![p[0]];
    let mut i = 0;
    while i < p.len() - 1 {
        let mut next = i + 1;
        for j in (i + 2..p.len()).rev() {
            if v.check_segment_from_valid(&p[i], &p[j]).is_ok() {
                next = j;
                break;
            }
        }
        out.push(p[next]);
        i = next;
    }
    drop_collinear(&out)
}

/// Corner cutting (Chaikin): each interior corner `p` between `a` and `b` is replaced by
/// `p + f·(a − p)` and `p + f·(b − p)` when the new straight cut between them is valid (the other
/// two pieces lie on already valid segments). Repeated `rounds` times; never longer.
pub fn smooth(v: &Validator, path: &[Joints], rounds: usize, f: f64) -> Vec<Joints> {
    let mut p = drop_collinear(path);
    let f = f.clamp(0.05, 0.45);
    for _ in 0..rounds {
        if p.len() <= 2 {
            break;
        }
        let mut out = vec![p[0]];
        for i in 1..p.len() - 1 {
            let (a, c, b) = (p[i - 1], p[i], p[i + 1]);
            let q1 = c + (a - c) * f;
            let q2 = c + (b - c) * f;
            if v.check_segment_from_valid(&q1, &q2).is_ok() && v.check(&q1).is_ok() {
                out.push(q1);
                out.push(q2);
            } else {
                out.push(c);
            }
        }
        out.push(p[p.len() - 1]);
        p = drop_collinear(&out);
    }
    p
}
