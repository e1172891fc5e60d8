//! Link meshes generated from the DH table: for joint `i`, a cylinder along the previous z axis
//! (offset `d`) and one along the new x axis (length `a`), both fixed in frame `i`, with a
//! sphere at each joint and a housing on each joint axis; the end-effector's bounding cylinder
//! on the tool frame.

use bevy::prelude::*;
use rpar_core::robot::{DOF, RobotModel, TOOL_FRAME};

/// One visible piece of the robot.
#[derive(Debug, Clone)]
pub struct Part {
    /// The frame it is fixed to (`0..=6`, or [`TOOL_FRAME`]).
    pub frame: usize,
    /// Its mesh, in its own frame.
    pub mesh: Mesh,
    /// Its placement in the frame.
    pub transform: Transform,
    /// It is the end-effector cylinder.
    pub tool: bool,
}

fn segment(frame: usize, a: Vec3, b: Vec3, radius: f32) -> Option<Part> {
    let d = b - a;
    let len = d.length();
    (len > 1e-3).then(|| Part {
        frame,
        mesh: Cylinder::new(radius, len).into(),
        transform: Transform::from_translation((a + b) / 2.0)
            .with_rotation(Quat::from_rotation_arc(Vec3::Y, d / len)),
        tool: false,
    })
}

/// The robot's parts at the size of its reach.
pub fn link_geometry(model: &RobotModel) -> Vec<Part> {
    let s = (model.reach() as f32 / 0.86).clamp(0.3, 3.0);
    let radius = [0.085, 0.07, 0.055, 0.045, 0.038, 0.032].map(|r| r * s);
    let mut parts = Vec::new();
    // The plinth on frame 0.
    parts.push(Part {
        frame: 0,
        mesh: Cylinder::new(radius[0] * 1.5, 0.02 * s).into(),
        transform: Transform::from_xyz(0.0, 0.0, 0.01 * s)
            .with_rotation(Quat::from_rotation_x(std::f32::consts::FRAC_PI_2)),
        tool: false,
    });
    for (i, link) in model.links.iter().enumerate().take(DOF) {
        let frame = i + 1;
        let dh = link.dh;
        let (sa, ca) = (dh.alpha.sin() as f32, dh.alpha.cos() as f32);
        let (a, d) = (dh.a as f32, dh.d as f32);
        let p = Vec3::new(-a, 0.0, 0.0);
        let z_prev = Vec3::new(0.0, sa, ca);
        let o_prev = p - d * z_prev;
        let r = radius[i];
        parts.extend(segment(frame, o_prev, p, r));
        parts.extend(segment(frame, p, Vec3::ZERO, r));
        // The housing of joint i on its axis, and a ball where segments meet.
        parts.extend(segment(
            frame,
            o_prev - z_prev * r * 1.2,
            o_prev + z_prev * r * 1.2,
            r * 1.15,
        ));
        parts.push(Part {
            frame,
            mesh: Sphere::new(r * 1.05).into(),
            transform: Transform::from_translation(p),
            tool: false,
        });
    }
    // A flange on the last frame.
    parts.push(Part {
        frame: DOF,
        mesh: Cylinder::new(radius[5] * 1.2, 0.012 * s).into(),
        transform: Transform::from_rotation(Quat::from_rotation_x(std::f32::consts::FRAC_PI_2)),
        tool: false,
    });
    let ee = &model.end_effector;
    let c = rpar_schedule::convert::transform_from_pose(&ee.tool_t_cylinder);
    let len = ee.length as f32;
    parts.push(Part {
        frame: TOOL_FRAME,
        mesh: Cylinder::new(ee.radius as f32, len).into(),
        transform: c * Transform::from_xyz(0.0, 0.0, len / 2.0)
            .with_rotation(Quat::from_rotation_x(std::f32::consts::FRAC_PI_2)),
        tool: true,
    });
    parts
}
