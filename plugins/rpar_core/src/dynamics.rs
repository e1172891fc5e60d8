//! The torque module: recursive Newton–Euler inverse dynamics, the gravity torque `τ_g(q)` that
//! holds the arm still (RNE with zero velocity and acceleration), potential and kinetic energy,
//! and the gravity effort of a joint-space path — the beam search's path cost in the paper.
//!
//! Link `i` moves with joint `i` about (or along) that joint's axis, which passes through the
//! origin of link frame `i`. Its centre of mass and inertia (about the centre of mass) are given
//! in link frame `i` (for DH robot files they are converted from the DH frame, the Robotics
//! Toolbox convention). Motor (armature) inertia and friction are not modelled.

use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

use crate::robot::{JointKind, Joints, MAX_DOF, RobotModel};

impl RobotModel {
    /// Inverse dynamics by recursive Newton–Euler in the world frame: the joint torques (N·m,
    /// or N for prismatic joints) that produce `qdd` at `(q, qd)` under gravity.
    pub fn rne(&self, q: &Joints, qd: &Joints, qdd: &Joints) -> Joints {
        let n = self.dof();
        let f = self.chain(q);
        let mut w = [Vector3::zeros(); MAX_DOF];
        let mut wd = [Vector3::zeros(); MAX_DOF];
        let mut acom = [Vector3::zeros(); MAX_DOF];
        let mut com = [Vector3::zeros(); MAX_DOF];
        let mut axes = [(Vector3::zeros(), Vector3::zeros()); MAX_DOF];
        // Base acceleration −g accounts for gravity on every link; `a_prev` is the acceleration
        // of the previous joint's axis point `o_prev`, a point of the previous body.
        let mut a_prev = -self.gravity;
        let mut o_prev = f[0].p;
        let (mut w_prev, mut wd_prev) = (Vector3::<f64>::zeros(), Vector3::<f64>::zeros());
        for i in 0..n {
            let (o, z) = self.joint_axis(&f, i);
            axes[i] = (o, z);
            let d = o - o_prev;
            // The joint's point as a point of the previous body.
            let mut ai = a_prev + wd_prev.cross(&d) + w_prev.cross(&w_prev.cross(&d));
            let (wi, wdi) = match self.links[i].kind {
                JointKind::Revolute => (
                    w_prev + z * qd[i],
                    wd_prev + z * qdd[i] + w_prev.cross(&(z * qd[i])),
                ),
                JointKind::Prismatic => {
                    ai += z * qdd[i] + 2.0 * w_prev.cross(&(z * qd[i]));
                    (w_prev, wd_prev)
                }
            };
            let c = f[i + 1].point(&self.links[i].com);
            let oc = c - o;
            acom[i] = ai + wdi.cross(&oc) + wi.cross(&wi.cross(&oc));
            com[i] = c;
            w[i] = wi;
            wd[i] = wdi;
            a_prev = ai;
            o_prev = o;
            w_prev = wi;
            wd_prev = wdi;
        }
        let still = qd.iter().all(|v| *v == 0.0) && qdd.iter().all(|v| *v == 0.0);
        let mut tau = Joints::zeros(n);
        let mut next = Outward::default();
        for i in (0..n).rev() {
            let link = &self.links[i];
            let r = f[i + 1].r;
            let moment = if still {
                Vector3::zeros()
            } else {
                let inertia: Matrix3<f64> = r * link.inertia * r.transpose();
                inertia * wd[i] + w[i].cross(&(inertia * w[i]))
            };
            tau[i] = next.take(link, axes[i], com[i], acom[i] * link.mass, Some(moment));
        }
        tau
    }

    /// Gravity torque `τ_g(q)` (N·m): what each joint must exert to hold the arm still, i.e.
    /// `rne(q, 0, 0)`. Equals `∂V/∂q` for the potential energy `V`.
    pub fn gravity_torque(&self, q: &Joints) -> Joints {
        let z = self.zeros();
        self.rne(q, &z, &z)
    }

    /// Potential energy `V(q) = −Σ m_i·gᵀ·c_i` (J), zero at the world origin.
    pub fn potential_energy(&self, q: &Joints) -> f64 {
        let f = self.chain(q);
        self.links
            .iter()
            .enumerate()
            .map(|(i, l)| -l.mass * self.gravity.dot(&f[i + 1].point(&l.com)))
            .sum()
    }
}

/// The backward pass of the Newton–Euler recursion: the force and moment that the links beyond
/// joint `i` exert on link `i − 1`, the moment taken about joint `i`'s axis point.
#[derive(Default)]
struct Outward {
    force: Vector3<f64>,
    moment: Vector3<f64>,
    at: Vector3<f64>,
}

impl Outward {
    /// Takes link `link` in: its joint axis `(o, z)`, its centre of mass `com`, the force
    /// `force` that accelerates it and, unless it is at rest, its moment of inertia's part
    /// (the RNE adds even a zero one, so its sums keep their order). Returns the joint's torque.
    fn take(
        &mut self,
        link: &crate::robot::Link,
        (o, z): (Vector3<f64>, Vector3<f64>),
        com: Vector3<f64>,
        force: Vector3<f64>,
        inertial: Option<Vector3<f64>>,
    ) -> f64 {
        let fi = self.force + force;
        let lever = (com - o).cross(&force);
        let ni =
            inertial.map_or(lever, |m| m + lever) + self.moment + (self.at - o).cross(&self.force);
        *self = Self {
            force: fi,
            moment: ni,
            at: o,
        };
        match link.kind {
            JointKind::Revolute => z.dot(&ni),
            JointKind::Prismatic => z.dot(&fi),
        }
    }
}

/// Gravity effort of a joint-space path.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Effort {
    /// `Σ_segments Σ_j |τ_g,j(q̄)·Δq_j|` (J): the mechanical work the joints do against gravity
    /// when no motor recovers energy, with `τ_g` taken at each segment's midpoint `q̄`.
    pub effort: f64,
    /// `Σ_segments τ_g(q̄)·Δq` (J): the net work, which approximates the change in potential
    /// energy from the first to the last configuration.
    pub net_work: f64,
    /// Peak `|τ_g,j|` over the path's configurations and segment midpoints, per joint (N·m).
    pub peak_torque: Vec<f64>,
}

/// The gravity effort of the path through `waypoints`.
pub fn path_effort(robot: &RobotModel, waypoints: &[Joints]) -> Effort {
    let mut e = Effort {
        peak_torque: vec![0.0; robot.dof()],
        ..Effort::default()
    };
    let peak = |tau: &Joints, peak: &mut [f64]| {
        for (p, t) in peak.iter_mut().zip(tau.iter()) {
            *p = p.max(t.abs());
        }
    };
    for q in waypoints {
        peak(&robot.gravity_torque(q), &mut e.peak_torque);
    }
    for pair in waypoints.windows(2) {
        let dq = pair[1] - pair[0];
        let mid = (pair[0] + pair[1]) * 0.5;
        let tau = robot.gravity_torque(&mid);
        peak(&tau, &mut e.peak_torque);
        e.effort += tau.component_mul(&dq).abs().sum();
        e.net_work += tau.dot(&dq);
    }
    e
}

/// The cumulative gravity effort at each sample of a path through `q` (J): 0 at the first, then
/// the running sum of [`segment_effort`] over the segments, so that its last value is the
/// path's [`Effort::effort`] up to the order of additions. The one curve of effort against
/// time: the window's playback plots and the runner's joint-profile plots both draw it.
pub fn cumulative_effort(robot: &RobotModel, q: &[Joints]) -> Vec<f64> {
    let mut out = Vec::with_capacity(q.len());
    let mut acc = 0.0;
    for (i, qi) in q.iter().enumerate() {
        if i > 0 {
            acc += segment_effort(robot, &q[i - 1], qi);
        }
        out.push(acc);
    }
    out
}

/// The gravity effort of one straight joint-space segment `a → b`, `Σ_j |τ_g,j(q̄)·Δq_j|` (J).
///
/// The beam search costs every candidate move with it, most of them moves of one joint. Only
/// the joints that move add to the sum, and `τ_g,j` depends on the links from `j` out only, so
/// the torques are worked out from the last link in to the first joint that moves, with the
/// backward pass of [`RobotModel::rne`] at rest. At rest every link's acceleration is `−g`
/// exactly and the moments of inertia vanish; the operations left are those of the full
/// recursion in the same order, so the result is the same number, to the bit
/// (`tests/dynamics.rs` compares them).
pub fn segment_effort(robot: &RobotModel, a: &Joints, b: &Joints) -> f64 {
    let d = b - a;
    let n = robot.dof();
    let Some(first) = (0..n).find(|&j| d[j] != 0.0) else {
        return 0.0;
    };
    let f = robot.chain(&((a + b) * 0.5));
    let accel = -robot.gravity;
    let mut tau = [0.0; MAX_DOF];
    let mut next = Outward::default();
    for i in (first..n).rev() {
        let link = &robot.links[i];
        let com = f[i + 1].point(&link.com);
        tau[i] = next.take(link, robot.joint_axis(&f, i), com, accel * link.mass, None);
    }
    // In joint order, as `Σ` over all joints adds (a joint that does not move adds zero).
    (first..n)
        .filter(|&j| d[j] != 0.0)
        .map(|j| (tau[j] * d[j]).abs())
        .sum()
}
