//! The numerical solvers: Levenberg–Marquardt (damped least squares) on the pose error of the
//! true chain, for arms with no closed form, for 7-joint arms across their redundancy, and as
//! the final Newton polish of closed-form solutions on URDF robots.

use nalgebra::{Matrix6, Rotation3, UnitQuaternion, Vector6};

use super::{IkError, IkSolution, SINGULAR_TOL, Singularity, wrap_into};
use crate::pose::Pose;
use crate::rng::SplitMix64;
use crate::robot::{Joints, RobotModel, Solver};

/// Position tolerance of a numerical solution (m).
pub const POS_TOL: f64 = 1e-9;
/// Rotation tolerance of a numerical solution (rad).
pub const ROT_TOL: f64 = 1e-9;

/// Deterministic extra starts beyond the seed, the home and the branch flips.
const RANDOM_STARTS: usize = 8;
/// Sweep values of the redundant joint of a 7-joint arm.
const SWEEP_VALUES: usize = 8;

/// A solve's settings.
#[derive(Clone, Copy)]
struct Dls {
    /// A joint held fixed at its start value.
    lock: Option<usize>,
    /// Pull toward this configuration in the Jacobian's null space (redundant arms).
    prefer: Option<Joints>,
    /// Iteration budget.
    iterations: usize,
}

/// The pose error `[p* − p; log(R*·Rᵀ)]` in the world frame.
fn pose_error(robot: &RobotModel, target: &Pose, q: &Joints) -> Vector6<f64> {
    frame_error(&robot.tool_frame_of(&robot.chain(q)), target)
}

/// The pose error of the tool frame `t` against the target.
fn frame_error(t: &crate::kinematics::LinkFrame, target: &Pose) -> Vector6<f64> {
    // The rotation error by the quaternion logarithm, which stays exact for tiny angles (the
    // trace-based angle of a rotation matrix cannot resolve below about 1e-8 rad).
    let current = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(t.r));
    let mut qe = *(target.rotation * current.inverse()).quaternion();
    if qe.w < 0.0 {
        qe = -qe;
    }
    let v = qe.imag();
    let sn = v.norm();
    let e_r = if sn < 1e-12 {
        v * 2.0
    } else {
        v * (2.0 * sn.atan2(qe.w) / sn)
    };
    let e_p = target.translation.vector - t.p;
    Vector6::new(e_p.x, e_p.y, e_p.z, e_r.x, e_r.y, e_r.z)
}

/// Iterations stop at machine-level errors: near a singularity a pose error of 1e-10 still
/// leaves joint errors of 1e-7.
fn converged(e: &Vector6<f64>) -> bool {
    e.fixed_rows::<3>(0).norm() < 1e-14 && e.fixed_rows::<3>(3).norm() < 1e-14
}

fn clamp(robot: &RobotModel, q: &mut Joints) {
    for (v, l) in q.iter_mut().zip(&robot.links) {
        *v = v.clamp(l.limits.0, l.limits.1);
    }
}

/// Levenberg–Marquardt from `q0`: the configuration reached and its pose error.
fn dls(robot: &RobotModel, target: &Pose, q0: &Joints, s: Dls) -> (Joints, Vector6<f64>) {
    let n = robot.dof();
    let mut q = *q0;
    clamp(robot, &mut q);
    let mut e = pose_error(robot, target, &q);
    let mut cost = e.norm_squared();
    let mut lambda = if cost < 1e-12 { 1e-12 } else { 1e-6 };
    for _ in 0..s.iterations {
        // Pulled toward a preferred configuration, the pose need only be well inside the
        // tolerances; otherwise iterate to machine precision.
        let done = match s.prefer {
            Some(_) => e.norm() < 1e-11,
            None => converged(&e),
        };
        if done {
            break;
        }
        let mut j = robot.jacobian(&q);
        if let Some(k) = s.lock {
            j.column_mut(k).fill(0.0);
        }
        let jjt: Matrix6<f64> = &j * j.transpose();
        let mut improved = false;
        for _ in 0..8 {
            let a = jjt + Matrix6::identity() * lambda;
            let Some(chol) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let y = chol.solve(&e);
            let mut dq = j.transpose() * y;
            if let Some(pref) = s.prefer {
                // (I − J⁺J)·v: motion toward the preferred configuration that leaves the tool
                // where it is, to first order.
                let mut v = (pref - q).to_dvector() * 0.5;
                if let Some(k) = s.lock {
                    v[k] = 0.0;
                }
                let jv = &j * &v;
                dq += v - j.transpose() * chol.solve(&jv);
            }
            let mut trial = q + Joints::from_dvector(&dq);
            clamp(robot, &mut trial);
            let et = pose_error(robot, target, &trial);
            let ct = et.norm_squared();
            if ct < cost || (s.prefer.is_some() && ct <= cost * 1.0001 + 1e-30) {
                q = trial;
                e = et;
                cost = ct;
                lambda = (lambda * 0.1).max(1e-12);
                improved = true;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
        debug_assert_eq!(q.len(), n);
    }
    (q, e)
}

/// Newton steps from a closed-form solution of a DH chain extracted with tolerances, on the
/// true chain: the polished configuration when it reaches the pose.
pub fn polish(robot: &RobotModel, target: &Pose, q: &Joints) -> Option<Joints> {
    // Plain Newton steps (a closed-form solution is within the extraction's 1e-9 of the
    // answer), one chain evaluation each, the Jacobian from the same frames.
    let mut q = *q;
    for _ in 0..4 {
        let frames = robot.chain(&q);
        let tool = robot.tool_frame_of(&frames);
        let e = frame_error(&tool, target);
        if converged(&e) {
            return Some(q);
        }
        let j = robot.jacobian_at(&frames, &tool.p);
        let jjt: Matrix6<f64> = &j * j.transpose();
        let chol = (jjt + Matrix6::identity() * 1e-14).cholesky()?;
        q += Joints::from_dvector(&(j.transpose() * chol.solve(&e)));
    }
    let e = pose_error(robot, target, &q);
    ok(&e).then_some(q)
}

fn ok(e: &Vector6<f64>) -> bool {
    e.fixed_rows::<3>(0).norm() < POS_TOL && e.fixed_rows::<3>(3).norm() < ROT_TOL
}

fn singular(robot: &RobotModel, q: &Joints) -> Singularity {
    let j = robot.jacobian(q);
    let sv = (&j * j.transpose()).symmetric_eigenvalues();
    let smallest = sv
        .iter()
        .fold(f64::INFINITY, |m, &v| m.min(v))
        .max(0.0)
        .sqrt();
    Singularity {
        jacobian: smallest < SINGULAR_TOL,
        ..Singularity::default()
    }
}

/// Each revolute joint moved by whole turns into its limits, nearest the seed.
fn wrapped(robot: &RobotModel, q: &Joints, seed: &Joints) -> Option<Joints> {
    let mut out = *q;
    for (i, l) in robot.links.iter().enumerate() {
        if robot.is_revolute(i) {
            out[i] = wrap_into(q[i], l.limits.0, l.limits.1, seed[i])?;
        } else if q[i] < l.limits.0 - 1e-12 || q[i] > l.limits.1 + 1e-12 {
            return None;
        }
    }
    Some(out)
}

fn solution(robot: &RobotModel, q: Joints, seed: &Joints) -> IkSolution {
    IkSolution {
        singular: singular(robot, &q),
        distance_to_seed: (q - seed).norm(),
        branch: None,
        q,
    }
}

/// The start configuration with joint values moved into the limits.
fn start(robot: &RobotModel, q: &Joints) -> Joints {
    let mut s = *q;
    clamp(robot, &mut s);
    s
}

/// One solve from the seed (with null-space motion toward the seed on a redundant arm): the
/// solution the probe-following loop wants, or `None` when it does not converge.
pub fn solve_nearest(robot: &RobotModel, target: &Pose, seed: &Joints) -> Option<IkSolution> {
    if seed.len() != robot.dof() {
        return None;
    }
    let redundant = matches!(robot.solver, Solver::Redundant { .. });
    let (mut q, mut e) = dls(
        robot,
        target,
        &start(robot, seed),
        Dls {
            lock: None,
            prefer: redundant.then_some(*seed),
            iterations: 100,
        },
    );
    if redundant && !ok(&e) && e.norm() < 1e-3 {
        // The pull toward the seed slows the last digits: finish without it.
        (q, e) = dls(
            robot,
            target,
            &q,
            Dls {
                lock: None,
                prefer: None,
                iterations: 20,
            },
        );
    }
    if !ok(&e) {
        return None;
    }
    let q = wrapped(robot, &q, seed)?;
    Some(solution(robot, q, seed))
}

/// The branch-diverse starts of a six-joint arm: the seed, the home, the shoulder and wrist
/// flips of the seed, and fixed pseudo-random configurations.
fn starts(robot: &RobotModel, seed: &Joints) -> Vec<Joints> {
    let pi = std::f64::consts::PI;
    let mut v = vec![start(robot, seed), start(robot, &robot.home)];
    let mut flip = *seed;
    if robot.dof() >= 6 {
        flip[0] += pi;
        v.push(start(robot, &flip));
        let mut wrist = *seed;
        wrist[3] += pi;
        wrist[4] = -wrist[4];
        wrist[5] += pi;
        v.push(start(robot, &wrist));
        let mut elbow = *seed;
        elbow[2] = -elbow[2];
        v.push(start(robot, &elbow));
    }
    let mut rng = SplitMix64::new(0x5EED_1C0F_FEE5);
    for _ in 0..RANDOM_STARTS {
        v.push(Joints::from_fn(robot.dof(), |i| {
            let (lo, hi) = robot.links[i].limits;
            rng.range(lo.max(-pi), hi.min(pi))
        }));
    }
    v
}

/// Every distinct solution found from the starts, within the limits, ordered by distance to
/// the seed; each reaches the pose to [`POS_TOL`] and [`ROT_TOL`].
pub fn solve_all(
    robot: &RobotModel,
    target: &Pose,
    seed: &Joints,
) -> Result<Vec<IkSolution>, IkError> {
    let seed = if seed.len() == robot.dof() {
        *seed
    } else {
        robot.home
    };
    // A target beyond every link stretched out cannot be reached.
    let from_base = (target.translation.vector - robot.mount.translation.vector).norm();
    if from_base > robot.reach() {
        return Err(IkError::OutOfReach {
            reason: "the tool is farther from the base than the stretched arm reaches",
            shortfall: from_base - robot.reach(),
        });
    }
    let mut found: Vec<IkSolution> = Vec::new();
    let mut best_miss = (f64::INFINITY, 0.0);
    let mut tries = 0;
    let mut keep = |q: Joints, e: Vector6<f64>, found: &mut Vec<IkSolution>| {
        let (mp, mr) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
        if mp + mr < best_miss.0 + best_miss.1 {
            best_miss = (mp, mr);
        }
        if !ok(&e) {
            return;
        }
        if let Some(w) = wrapped(robot, &q, &seed)
            && !found.iter().any(|s| (s.q - w).amax() < 1e-6)
        {
            found.push(solution(robot, w, &seed));
        }
    };
    // Branch-diverse starts (the seed first), free; on a redundant arm the seed's solve pulls
    // toward the seed in the null space.
    let redundant = matches!(robot.solver, Solver::Redundant { .. });
    for (k, s0) in starts(robot, &seed).into_iter().enumerate() {
        tries += 1;
        let (q, e) = dls(
            robot,
            target,
            &s0,
            Dls {
                lock: None,
                prefer: (redundant && k == 0).then_some(seed),
                iterations: 60,
            },
        );
        keep(q, e, &mut found);
    }
    // Across the redundancy: the swept joint held at values over its range.
    if let Solver::Redundant { swept } = robot.solver {
        let (lo, hi) = robot.links[swept].limits;
        let (lo, hi) = (lo.max(-std::f64::consts::PI), hi.min(std::f64::consts::PI));
        let bases: Vec<Joints> = std::iter::once(seed)
            .chain(found.iter().map(|s| s.q))
            .take(2)
            .collect();
        for k in 0..SWEEP_VALUES {
            let v = lo + (hi - lo) * (k as f64 + 0.5) / SWEEP_VALUES as f64;
            for base in &bases {
                let mut s0 = start(robot, base);
                s0[swept] = v;
                tries += 1;
                let (q, e) = dls(
                    robot,
                    target,
                    &s0,
                    Dls {
                        lock: Some(swept),
                        prefer: None,
                        iterations: 60,
                    },
                );
                keep(q, e, &mut found);
            }
        }
    }
    if found.is_empty() {
        return Err(IkError::NotFound {
            starts: tries,
            miss_m: best_miss.0,
            miss_deg: best_miss.1.to_degrees(),
        });
    }
    found.sort_by(|a, b| a.distance_to_seed.total_cmp(&b.distance_to_seed));
    Ok(found)
}
