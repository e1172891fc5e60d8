//! Forward kinematics, the geometric Jacobian and manipulability of a [`RobotModel`].
//!
//! The chain is composed with plain rotation matrices (`LinkFrame`) for speed and converted to
//! [`Pose`] at the boundary.

use nalgebra::{Isometry3, Matrix3, Matrix6xX, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::pose::Pose;
use crate::robot::{Dh, JointKind, Joints, Link, MAX_DOF, RobotModel};

/// Every frame of the chain at one configuration, in the world frame (marker B).
#[derive(Clone, Debug)]
pub struct ChainFrames {
    /// `world_T_i` for `i = 0..=n`: the base frame 0 (the mount) and the link frames.
    pub links: Vec<Pose>,
    /// `world_T_flange`.
    pub flange: Pose,
    /// `world_T_tool`.
    pub tool: Pose,
}

impl ChainFrames {
    /// The pose of frame `i` in the numbering of critical parts: `0..=n` the base and links,
    /// `n + 1` the tool.
    pub fn frame(&self, i: usize) -> Pose {
        self.links.get(i).copied().unwrap_or(self.tool)
    }
}

/// The world frames `0..=n` of the chain at one configuration, stored inline.
#[derive(Clone, Copy, Debug)]
pub struct Frames {
    f: [LinkFrame; MAX_DOF + 1],
    len: u8,
}

impl std::ops::Deref for Frames {
    type Target = [LinkFrame];
    fn deref(&self) -> &[LinkFrame] {
        &self.f[..self.len as usize]
    }
}

impl Frames {
    /// The last link frame `n`.
    pub fn last(&self) -> &LinkFrame {
        &self.f[self.len as usize - 1]
    }
}

/// A rigid frame as a rotation matrix and an origin, the fast form used inside the chain.
#[derive(Clone, Copy, Debug, PartialEq)]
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

    /// The inverse frame.
    pub fn inverse(&self) -> LinkFrame {
        let rt = self.r.transpose();
        LinkFrame {
            p: -(rt * self.p),
            r: rt,
        }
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

    /// A point given in this frame, in world coordinates.
    pub fn point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.p + self.r * p
    }

    /// This frame moved by joint `link` at `q`: `self · origin · motion(q)`, where `self` is the
    /// previous link frame.
    pub fn joint(&self, origin: &LinkFrame, link: &Link, q: f64) -> LinkFrame {
        let j = self.compose(origin);
        match link.kind {
            JointKind::Revolute => LinkFrame {
                r: rotate_about(&j.r, link.axis_kind, &link.axis, q),
                p: j.p,
            },
            JointKind::Prismatic => LinkFrame {
                r: j.r,
                p: j.p + j.r * (link.axis * q),
            },
        }
    }
}

/// How a joint axis is stored for the chain's products: a coordinate axis (with its sign), whose
/// rotation only turns two columns, or any other direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AxisKind {
    /// `±e_i`: the columns `a` and `b` (the other two axes, in cyclic order) turn.
    Unit {
        /// First column that turns.
        a: usize,
        /// Second column that turns.
        b: usize,
        /// `+1` or `−1`.
        sign: f64,
    },
    /// Any other unit direction.
    General,
}

impl AxisKind {
    /// The kind of a unit axis.
    pub fn of(axis: &Vector3<f64>) -> Self {
        for i in [2, 0, 1] {
            let (a, b) = ((i + 1) % 3, (i + 2) % 3);
            if axis[i].abs() == 1.0 && axis[a] == 0.0 && axis[b] == 0.0 {
                return AxisKind::Unit {
                    a,
                    b,
                    sign: axis[i],
                };
            }
        }
        AxisKind::General
    }
}

/// `r · Rot(axis, q)`, with the fast form for coordinate axes.
fn rotate_about(r: &Matrix3<f64>, kind: AxisKind, axis: &Vector3<f64>, q: f64) -> Matrix3<f64> {
    let (s, c) = q.sin_cos();
    match kind {
        AxisKind::Unit { a, b, sign } => {
            let s = s * sign;
            let (ca, cb) = (r.column(a).into_owned(), r.column(b).into_owned());
            let mut out = *r;
            out.set_column(a, &(ca * c + cb * s));
            out.set_column(b, &(cb * c - ca * s));
            out
        }
        AxisKind::General => {
            let rot = Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(*axis), q);
            r * rot.matrix()
        }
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

/// The DH transform `A = Rz(θ)·Tz(d)·Tx(a)·Rx(α)` for `θ = sign·q + offset`, as a
/// [`LinkFrame`].
pub fn dh_frame(dh: &Dh, q: f64) -> LinkFrame {
    dh_frame_theta(dh, dh.theta(q))
}

/// The DH transform at the DH angle `θ`.
pub fn dh_frame_theta(dh: &Dh, theta: f64) -> LinkFrame {
    let (st, ct) = theta.sin_cos();
    dh_frame_sc(dh, (st, ct), alpha_sin_cos(dh.alpha))
}

/// The DH transform from the sines and cosines of `θ` and `α`, for solvers that have them.
pub fn dh_frame_sc(dh: &Dh, (st, ct): (f64, f64), (sa, ca): (f64, f64)) -> LinkFrame {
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
    /// World frames `0..=n` of the chain as [`LinkFrame`]s (the fast form).
    pub fn chain(&self, q: &Joints) -> Frames {
        debug_assert_eq!(q.len(), self.dof(), "joint vector of the wrong length");
        let base = LinkFrame::from_pose(&self.mount);
        let mut f = Frames {
            f: [base; MAX_DOF + 1],
            len: (self.dof() + 1) as u8,
        };
        for (i, link) in self.links.iter().enumerate() {
            f.f[i + 1] = f.f[i].joint(&link.origin_frame, link, q[i]);
        }
        f
    }

    /// The DH parameters when they are this robot exactly (DH robot files): the fast path of
    /// the chain's products.
    pub(crate) fn exact_dh(&self) -> Option<&[Dh; 6]> {
        self.solver
            .dh()
            .filter(|c| c.exact && self.links.len() == 6)
            .map(|c| &c.dh)
    }

    /// The world flange frame from the chain frames.
    pub fn flange_frame(&self, frames: &Frames) -> LinkFrame {
        frames.last().compose(&self.flange_lf())
    }

    /// `link_n_T_flange` as a [`LinkFrame`] (kept with the links when the flange is as loaded).
    fn flange_lf(&self) -> LinkFrame {
        match &self.flange_cache {
            (f, p) if *p == self.flange => *f,
            _ => LinkFrame::from_pose(&self.flange),
        }
    }

    /// The world tool frame from the chain frames.
    pub fn tool_frame_of(&self, frames: &Frames) -> LinkFrame {
        self.flange_frame(frames)
            .compose(&LinkFrame::from_pose(&self.tool))
    }

    /// The world axis of joint `j` (0-based) from the chain frames: a point on it and its unit
    /// direction.
    pub fn joint_axis(&self, frames: &Frames, j: usize) -> (Vector3<f64>, Vector3<f64>) {
        let f = &frames[j + 1];
        (f.p, f.r * self.links[j].axis)
    }

    /// All link frames, the flange and the tool frame at `q`.
    pub fn fk_frames(&self, q: &Joints) -> ChainFrames {
        let f = self.chain(q);
        let flange = self.flange_frame(&f);
        ChainFrames {
            links: f.iter().map(LinkFrame::to_pose).collect(),
            flange: flange.to_pose(),
            tool: flange.compose(&LinkFrame::from_pose(&self.tool)).to_pose(),
        }
    }

    /// `world_T_tool` at `q`.
    pub fn fk(&self, q: &Joints) -> Pose {
        debug_assert_eq!(q.len(), self.dof(), "joint vector of the wrong length");
        let mut t = LinkFrame::from_pose(&self.mount);
        if let Some(dh) = self.exact_dh() {
            // DH frame 6 is the flange of a DH robot file.
            for (d, &qi) in dh.iter().zip(q.iter()) {
                t = t.compose(&dh_frame(d, qi));
            }
            return t.compose(&LinkFrame::from_pose(&self.tool)).to_pose();
        }
        for (link, &qi) in self.links.iter().zip(q.iter()) {
            t = t.joint(&link.origin_frame, link, qi);
        }
        t.compose(&self.flange_lf())
            .compose(&LinkFrame::from_pose(&self.tool))
            .to_pose()
    }

    /// `world_T_cylinder`: the end-effector bounding cylinder's base frame at `q` (axis = its z).
    pub fn end_effector_pose(&self, q: &Joints) -> Pose {
        self.fk(q) * self.end_effector.tool_t_cylinder
    }

    /// The geometric Jacobian (6×n) at the tool point in the world frame: rows
    /// `vx vy vz wx wy wz`, so that `[v; ω] = J · q̇`.
    pub fn jacobian(&self, q: &Joints) -> Matrix6xX<f64> {
        let f = self.chain(q);
        let tool = self.tool_frame_of(&f);
        self.jacobian_at(&f, &tool.p)
    }

    /// The geometric Jacobian of the point `pe` (world) from the chain frames.
    pub fn jacobian_at(&self, frames: &Frames, pe: &Vector3<f64>) -> Matrix6xX<f64> {
        let mut j = Matrix6xX::zeros(self.dof());
        for (i, link) in self.links.iter().enumerate() {
            let (o, z) = self.joint_axis(frames, i);
            let (v, w) = match link.kind {
                JointKind::Revolute => (z.cross(&(pe - o)), z),
                JointKind::Prismatic => (z, Vector3::zeros()),
            };
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&w);
        }
        j
    }

    /// Yoshikawa's manipulability `√det(J·Jᵀ)` (zero at singularities): `|det J|` for six
    /// joints, which keeps full precision near a singularity.
    pub fn manipulability(&self, q: &Joints) -> f64 {
        let j = self.jacobian(q);
        if j.ncols() == 6 {
            let square: nalgebra::Matrix6<f64> = j.fixed_columns::<6>(0).into_owned();
            square.determinant().abs()
        } else {
            (&j * j.transpose()).determinant().max(0.0).sqrt()
        }
    }
}
