//! Forward kinematics, the geometric Jacobian and manipulability of a [`RobotModel`].
//!
//! The chain is composed with plain rotation matrices (`LinkFrame`) for speed and converted to
//! [`Pose`] at the boundary.

use nalgebra::{Isometry3, Matrix3, Matrix6, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::pose::Pose;
use crate::robot::{DOF, Dh, Joints, RobotModel};

/// Every frame of the chain at one configuration, in the world frame (marker B).
#[derive(Clone, Debug)]
pub struct ChainFrames {
    /// `world_T_i` for `i = 0..=6`: the base frame 0 (the mount) and the six link frames.
    pub links: [Pose; DOF + 1],
    /// `world_T_tool`.
    pub tool: Pose,
}

/// A rigid frame as a rotation matrix and an origin, the fast form used inside the chain.
#[derive(Clone, Copy, Debug)]
pub struct LinkFrame {
    /// Rotation (columns are the frame's axes in world coordinates).
    pub r: Matrix3<f64>,
    /// Origin in world coordinates.
    pub p: Vector3<f64>,
}

impl LinkFrame {
    /// The frame of a pose.
    pub fn from_pose(pose: &Pose) -> Self {
        Self {
            r: *pose.rotation.to_rotation_matrix().matrix(),
            p: pose.translation.vector,
        }
    }

    /// The pose of this frame.
    pub fn to_pose(&self) -> Pose {
        let rot = Rotation3::from_matrix_unchecked(self.r);
        Isometry3::from_parts(
            Translation3::from(self.p),
            UnitQuaternion::from_rotation_matrix(&rot),
        )
    }

    /// `self · other`.
    pub fn compose(&self, other: &LinkFrame) -> LinkFrame {
        LinkFrame {
            r: self.r * other.r,
            p: self.p + self.r * other.p,
        }
    }

    /// The z axis (a joint axis for DH frames).
    pub fn z(&self) -> Vector3<f64> {
        self.r.column(2).into_owned()
    }
}

/// `sin α, cos α`, exact for the twists DH tables use (0, ±90°, 180°).
pub fn alpha_sin_cos(alpha: f64) -> (f64, f64) {
    use std::f64::consts::{FRAC_PI_2, PI};
    const EPS: f64 = 1e-15;
    if alpha.abs() < EPS {
        (0.0, 1.0)
    } else if (alpha - FRAC_PI_2).abs() < EPS {
        (1.0, 0.0)
    } else if (alpha + FRAC_PI_2).abs() < EPS {
        (-1.0, 0.0)
    } else if (alpha.abs() - PI).abs() < EPS {
        (0.0, -1.0)
    } else {
        alpha.sin_cos()
    }
}

/// The DH transform `A = Rz(θ)·Tz(d)·Tx(a)·Rx(α)` for `θ = q + offset`, as a [`LinkFrame`].
pub fn dh_frame(dh: &Dh, q: f64) -> LinkFrame {
    let (st, ct) = (q + dh.offset).sin_cos();
    let (sa, ca) = alpha_sin_cos(dh.alpha);
    #[rustfmt::skip]
    let r = Matrix3::new(
        ct, -st * ca,  st * sa,
        st,  ct * ca, -ct * sa,
        0.0,      sa,       ca,
    );
    LinkFrame {
        r,
        p: Vector3::new(dh.a * ct, dh.a * st, dh.d),
    }
}

/// The DH transform as a [`Pose`].
pub fn dh_transform(dh: &Dh, q: f64) -> Pose {
    dh_frame(dh, q).to_pose()
}

impl RobotModel {
    /// World frames `0..=6` of the chain as [`LinkFrame`]s (the fast form).
    pub fn chain(&self, q: &Joints) -> [LinkFrame; DOF + 1] {
        let mut f = [LinkFrame::from_pose(&self.mount); DOF + 1];
        for i in 0..DOF {
            f[i + 1] = f[i].compose(&dh_frame(&self.links[i].dh, q[i]));
        }
        f
    }

    /// All link frames and the tool frame at `q`.
    pub fn fk_frames(&self, q: &Joints) -> ChainFrames {
        let f = self.chain(q);
        let links = f.map(|x| x.to_pose());
        ChainFrames {
            tool: links[DOF] * self.tool,
            links,
        }
    }

    /// `world_T_tool` at `q`.
    pub fn fk(&self, q: &Joints) -> Pose {
        let mut t = LinkFrame::from_pose(&self.mount);
        for i in 0..DOF {
            t = t.compose(&dh_frame(&self.links[i].dh, q[i]));
        }
        t.compose(&LinkFrame::from_pose(&self.tool)).to_pose()
    }

    /// `world_T_cylinder`: the end-effector bounding cylinder's base frame at `q` (axis = its z).
    pub fn end_effector_pose(&self, q: &Joints) -> Pose {
        self.fk(q) * self.end_effector.tool_t_cylinder
    }

    /// The geometric Jacobian at the tool point in the world frame: rows `vx vy vz wx wy wz`,
    /// so that `[v; ω] = J · q̇`.
    pub fn jacobian(&self, q: &Joints) -> Matrix6<f64> {
        let f = self.chain(q);
        let tool = f[DOF].compose(&LinkFrame::from_pose(&self.tool));
        jacobian_at(&f, &tool.p)
    }

    /// Yoshikawa's manipulability `√det(J·Jᵀ)`, which for a square Jacobian is `|det J|`
    /// (zero at singularities).
    pub fn manipulability(&self, q: &Joints) -> f64 {
        self.jacobian(q).determinant().abs()
    }
}

/// The geometric Jacobian of the point `pe` (world) from the chain frames.
pub fn jacobian_at(frames: &[LinkFrame; DOF + 1], pe: &Vector3<f64>) -> Matrix6<f64> {
    let mut j = Matrix6::zeros();
    for (i, frame) in frames.iter().take(DOF).enumerate() {
        let z = frame.z();
        let v = z.cross(&(pe - frame.p));
        j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
        j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
    }
    j
}
