//! The torque module: recursive Newton–Euler inverse dynamics, the gravity torque `τ_g(q)` that
//! holds the arm still (RNE with zero velocity and acceleration), potential and kinetic energy,
//! and the gravity effort of a joint-space path — the beam search's path cost in the paper.
//!
//! Link `i` is rigidly attached to DH frame `i` and rotates about the z axis of frame `i − 1`.
//! Its centre of mass and inertia (about the centre of mass) are given in frame `i`, as in the
//! Robotics Toolbox. Motor (armature) inertia and friction are not modelled.

use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

use crate::robot::{DOF, Joints, RobotModel};

impl RobotModel {
    /// Inverse dynamics by recursive Newton–Euler in the world frame: the joint torques (N·m)
    /// that produce `qdd` at `(q, qd)` under gravity.
    pub fn rne(&self, q: &Joints, qd: &Joints, qdd: &Joints) -> Joints {
        let f = self.chain(q);
        let mut w = [Vector3::zeros(); DOF];
        let mut wd = [Vector3::zeros(); DOF];
        let mut acom = [Vector3::zeros(); DOF];
        let mut com = [Vector3::zeros(); DOF];
        // Base acceleration −g accounts for gravity on every link.
        let mut a_prev = -self.gravity;
        let (mut w_prev, mut wd_prev) = (Vector3::zeros(), Vector3::zeros());
        for i in 0..DOF {
            let z = f[i].z();
            let wi = w_prev + z * qd[i];
            let wdi = wd_prev + z * qdd[i] + w_prev.cross(&(z * qd[i]));
            let d = f[i + 1].p - f[i].p;
            let c = f[i + 1].p + f[i + 1].r * self.links[i].com;
            let oc = c - f[i + 1].p;
            let ai = a_prev + wdi.cross(&d) + wi.cross(&wi.cross(&d));
            acom[i] = ai + wdi.cross(&oc) + wi.cross(&wi.cross(&oc));
            com[i] = c;
            w[i] = wi;
            wd[i] = wdi;
            a_prev = ai;
            w_prev = wi;
            wd_prev = wdi;
        }
        let mut tau = Joints::zeros();
        let mut f_next = Vector3::zeros();
        // Moment about the origin of frame i, where the next joint's axis passes.
        let mut n_next = Vector3::zeros();
        for i in (0..DOF).rev() {
            let link = &self.links[i];
            let r = f[i + 1].r;
            let force = acom[i] * link.mass;
            let moment = if qd.iter().all(|v| *v == 0.0) && qdd.iter().all(|v| *v == 0.0) {
                Vector3::zeros()
            } else {
                let inertia: Matrix3<f64> = r * link.inertia * r.transpose();
                inertia * wd[i] + w[i].cross(&(inertia * w[i]))
            };
            let o_prev = f[i].p;
            let fi = f_next + force;
            let ni = moment
                + (com[i] - o_prev).cross(&force)
                + n_next
                + (f[i + 1].p - o_prev).cross(&f_next);
            tau[i] = f[i].z().dot(&ni);
            f_next = fi;
            n_next = ni;
        }
        tau
    }

    /// Gravity torque `τ_g(q)` (N·m): what each joint must exert to hold the arm still, i.e.
    /// `rne(q, 0, 0)`. Equals `∂V/∂q` for the potential energy `V`.
    pub fn gravity_torque(&self, q: &Joints) -> Joints {
        let z = Joints::zeros();
        self.rne(q, &z, &z)
    }

    /// Potential energy `V(q) = −Σ m_i·gᵀ·c_i` (J), zero at the world origin.
    pub fn potential_energy(&self, q: &Joints) -> f64 {
        let f = self.chain(q);
        (0..DOF)
            .map(|i| {
                let c = f[i + 1].p + f[i + 1].r * self.links[i].com;
                -self.links[i].mass * self.gravity.dot(&c)
            })
            .sum()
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
    pub peak_torque: [f64; DOF],
}

/// The gravity effort of the path through `waypoints`.
pub fn path_effort(robot: &RobotModel, waypoints: &[Joints]) -> Effort {
    let mut e = Effort::default();
    let peak = |tau: &Joints, peak: &mut [f64; DOF]| {
        for j in 0..DOF {
            peak[j] = peak[j].max(tau[j].abs());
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

/// The gravity effort of one straight joint-space segment `a → b`, `Σ_j |τ_g,j(q̄)·Δq_j|` (J).
pub fn segment_effort(robot: &RobotModel, a: &Joints, b: &Joints) -> f64 {
    let tau = robot.gravity_torque(&((a + b) * 0.5));
    tau.component_mul(&(b - a)).abs().sum()
}
