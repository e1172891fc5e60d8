//! Conversions between the core's nalgebra poses (f64, OpenCV camera axes) and Bevy's glam
//! transforms (f32, Bevy camera axes): the one bridge every plugin uses, free of OpenCV.

use bevy::math::{DQuat, DVec3, Quat, Vec3};
use bevy::prelude::Transform;
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use rpar_core::pose::Pose;

/// A core pose as a Bevy transform (same frames, f32).
pub fn transform_from_pose(pose: &Pose) -> Transform {
    let t = pose.translation.vector;
    let q = pose.rotation;
    Transform {
        translation: Vec3::new(t.x as f32, t.y as f32, t.z as f32),
        rotation: Quat::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
        scale: Vec3::ONE,
    }
}

/// A Bevy transform's translation and rotation as a core pose (scale is ignored).
pub fn pose_from_transform(t: &Transform) -> Pose {
    let p = t.translation.as_dvec3();
    let q: DQuat = t.rotation.as_dquat().normalize();
    Pose::from_parts(
        Translation3::new(p.x, p.y, p.z),
        UnitQuaternion::new_normalize(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z)),
    )
}

/// A core vector as a Bevy vector.
pub fn vec3(v: &Vector3<f64>) -> Vec3 {
    Vec3::new(v.x as f32, v.y as f32, v.z as f32)
}

/// A Bevy vector as a core vector.
pub fn vector3(v: Vec3) -> Vector3<f64> {
    let d: DVec3 = v.as_dvec3();
    Vector3::new(d.x, d.y, d.z)
}

/// OpenCV's camera frame (x right, y down, z forward) to Bevy's camera frame (x right, y up,
/// looking down −z): a half turn about x. `base_T_bevycam = base_T_cvcam · CV_T_BEVY`.
pub fn cv_t_bevy() -> Pose {
    Pose::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    )
}

/// The Bevy camera transform for an OpenCV `base_T_camera`.
pub fn camera_transform(base_t_camera: &Pose) -> Transform {
    transform_from_pose(&(base_t_camera * cv_t_bevy()))
}
