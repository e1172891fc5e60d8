//! Rigid transforms: the one pose type of the core, its conversions and text forms.

use nalgebra::{Isometry3, Matrix4, Translation3, UnitQuaternion, Vector3};

/// A rigid transform `a_T_b`: maps coordinates in frame `b` into frame `a`.
pub type Pose = Isometry3<f64>;

/// Builds a pose from a translation (m) and roll-pitch-yaw angles (rad, `R = Rz(yaw)·Ry(pitch)·Rx(roll)`,
/// the URDF convention).
pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Pose {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

/// Builds a pose from a translation and a quaternion given as `w, x, y, z` (normalised here).
///
/// Returns `None` for a zero quaternion.
pub fn from_xyz_wxyz(xyz: [f64; 3], wxyz: [f64; 4]) -> Option<Pose> {
    let q = nalgebra::Quaternion::new(wxyz[0], wxyz[1], wxyz[2], wxyz[3]);
    if q.norm() < 1e-12 || !q.norm().is_finite() {
        return None;
    }
    Some(Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_quaternion(q),
    ))
}

/// The pose as `[x, y, z, qw, qx, qy, qz]`, with `qw ≥ 0`.
pub fn to_xyz_wxyz(pose: &Pose) -> [f64; 7] {
    let t = pose.translation.vector;
    let mut q = *pose.rotation.quaternion();
    if q.w < 0.0 {
        q = -q;
    }
    [t.x, t.y, t.z, q.w, q.i, q.j, q.k]
}

/// The homogeneous 4×4 matrix, row-major, as nested arrays (the JSON shape of the CLI).
pub fn to_rows(pose: &Pose) -> [[f64; 4]; 4] {
    let m: Matrix4<f64> = pose.to_homogeneous();
    let mut rows = [[0.0; 4]; 4];
    for (r, row) in rows.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = m[(r, c)];
        }
    }
    rows
}

/// Translation and rotation distance between two poses: `(|Δp| in m, angle in rad)`.
pub fn distance(a: &Pose, b: &Pose) -> (f64, f64) {
    let dp = (a.translation.vector - b.translation.vector).norm();
    let da = a.rotation.angle_to(&b.rotation);
    (dp, da)
}

/// `pose` moved by `d`, in the frame it is given in: a rotation `d[0..3]` (axis × angle) and a
/// translation `d[3..6]`, the parameters of a pose fit's Jacobian and covariance.
pub fn perturbed(pose: &Pose, d: &[f64; 6]) -> Pose {
    let r = UnitQuaternion::from_scaled_axis(Vector3::new(d[0], d[1], d[2]));
    Pose::from_parts(
        (pose.translation.vector + Vector3::new(d[3], d[4], d[5])).into(),
        r * pose.rotation,
    )
}

/// The z axis of a pose's rotation (the approach direction of a tool frame).
pub fn z_axis(pose: &Pose) -> Vector3<f64> {
    pose.rotation * Vector3::z()
}

/// `base_T_camera` in OpenCV camera axes (x right, y down, z forward) for a camera at `eye`
/// looking at `target` with the image's down direction towards −z; why not, when the eye and
/// target coincide or the view is straight up or down.
pub fn looking_at(eye: &Vector3<f64>, target: &Vector3<f64>) -> Result<Pose, &'static str> {
    let z = target - eye;
    if z.norm() < 1e-6 {
        return Err("eye and target must differ");
    }
    let z = z.normalize();
    let down = -Vector3::z();
    let y = down - z * down.dot(&z);
    if y.norm() < 1e-6 {
        return Err("the view must not be straight up or down");
    }
    let y = y.normalize();
    let x = y.cross(&z);
    let r = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[x, y, z]));
    Ok(Pose::from_parts(
        (*eye).into(),
        nalgebra::UnitQuaternion::from_rotation_matrix(&r),
    ))
}
