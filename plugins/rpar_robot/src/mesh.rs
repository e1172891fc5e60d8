//! The robot's visible parts. A URDF robot is drawn with its visual meshes and primitives at
//! their visual origins, scales and colours; the mesh files are read on the compute pool
//! ([`MeshRequest`], [`read_meshes`]) so that the window never stalls. A DH robot (no visuals) is
//! drawn from its chain: for each link a cylinder along its joint axis and one to the next joint,
//! a housing on the joint axis, and a flange. The end-effector's bounding cylinder is drawn on
//! the tool frame.

use bevy::asset::RenderAssetUsages;
use bevy::mesh::{Indices, PrimitiveTopology};
use bevy::prelude::*;
use rpar_core::robot::{Geometry, RobotModel};

/// One visible piece of the robot.
#[derive(Debug, Clone)]
pub struct Part {
    /// The frame it is fixed to (`0..=n`, or [`RobotModel::tool_frame`]).
    pub frame: usize,
    /// Its mesh, in its own frame.
    pub mesh: Mesh,
    /// Its placement in the frame.
    pub transform: Transform,
    /// It is the end-effector cylinder.
    pub tool: bool,
    /// Its own colour (URDF material or mesh colour), shown while the robot is valid.
    pub rgba: Option<[f32; 4]>,
}

/// A ball of `radius` with 32 × 16 faces (1,024 triangles). Bevy's default sphere is an
/// icosphere of 20,480, far more than a joint or a URDF sphere needs on screen.
fn ball(radius: f32) -> Mesh {
    Sphere::new(radius).mesh().uv(32, 16)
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
        rgba: None,
    })
}

fn v3(v: &nalgebra::Vector3<f64>) -> Vec3 {
    Vec3::new(v.x as f32, v.y as f32, v.z as f32)
}

/// A Bevy mesh from triangles read from a file, with the file's colours as vertex colours.
pub fn triangle_mesh(t: &rpar_core::robot::collision::Triangles) -> Mesh {
    let mut mesh = Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::RENDER_WORLD | RenderAssetUsages::MAIN_WORLD,
    )
    .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, t.positions.clone())
    .with_inserted_attribute(Mesh::ATTRIBUTE_NORMAL, t.normals.clone())
    .with_inserted_indices(Indices::U32(t.indices.clone()));
    if let Some(colors) = &t.colors {
        let linear: Vec<[f32; 4]> = colors
            .iter()
            .map(|c| {
                Color::srgba(c[0], c[1], c[2], c[3])
                    .to_linear()
                    .to_f32_array()
            })
            .collect();
        mesh.insert_attribute(Mesh::ATTRIBUTE_COLOR, linear);
    }
    mesh
}

/// A visual mesh file to read, and where its part goes.
#[derive(Debug, Clone)]
pub struct MeshRequest {
    /// The frame it is fixed to.
    pub frame: usize,
    /// Its placement in the frame.
    pub transform: Transform,
    /// The description's colour, which wins over the file's.
    pub rgba: Option<[f32; 4]>,
    /// The file.
    pub path: std::path::PathBuf,
    /// Scale per axis.
    pub scale: [f64; 3],
}

/// Reads every requested mesh file (run on the compute pool).
pub fn read_meshes(
    requests: Vec<MeshRequest>,
) -> Vec<(
    MeshRequest,
    Result<rpar_core::robot::collision::Triangles, rpar_core::robot::collision::MeshError>,
)> {
    requests
        .into_iter()
        .map(|r| {
            let t = rpar_core::robot::collision::triangles(&r.path, r.scale);
            (r, t)
        })
        .collect()
}

/// The part of a mesh that was read, or a small sphere where it could not be.
pub fn mesh_part(
    request: &MeshRequest,
    triangles: &Result<
        rpar_core::robot::collision::Triangles,
        rpar_core::robot::collision::MeshError,
    >,
) -> Part {
    let (mesh, rgba) = match triangles {
        // The description's colour wins; else the file's colours, on a white material.
        Ok(t) => match request.rgba {
            Some(c) => {
                let mut plain = t.clone();
                plain.colors = None;
                (triangle_mesh(&plain), Some(c))
            }
            None => (
                triangle_mesh(t),
                t.colors.as_ref().map(|_| [1.0, 1.0, 1.0, 1.0]),
            ),
        },
        Err(_) => (ball(0.03), request.rgba),
    };
    Part {
        frame: request.frame,
        mesh,
        transform: request.transform,
        tool: false,
        rgba,
    }
}

/// The parts from a URDF robot's visuals that need no file, and the mesh files to read.
fn visual_parts(model: &RobotModel) -> (Vec<Part>, Vec<MeshRequest>) {
    let mut parts = Vec::new();
    let mut requests = Vec::new();
    for v in &model.visuals {
        let place = rpar_schedule::convert::transform_from_pose(&v.origin);
        // URDF cylinders are about z; Bevy's about y.
        let z_up = Transform::from_rotation(Quat::from_rotation_x(std::f32::consts::FRAC_PI_2));
        let (mesh, transform, rgba): (Mesh, Transform, Option<[f32; 4]>) = match &v.geometry {
            Geometry::Box(s) => (
                Cuboid::new(s[0] as f32, s[1] as f32, s[2] as f32).into(),
                place,
                v.rgba,
            ),
            Geometry::Cylinder { radius, length } => (
                Cylinder::new(*radius as f32, *length as f32).into(),
                place * z_up,
                v.rgba,
            ),
            Geometry::Sphere(r) => (ball(*r as f32), place, v.rgba),
            Geometry::Mesh {
                path: Some(path),
                scale,
                ..
            } => {
                requests.push(MeshRequest {
                    frame: v.frame,
                    transform: place,
                    rgba: v.rgba,
                    path: path.clone(),
                    scale: *scale,
                });
                continue;
            }
            Geometry::Mesh { path: None, .. } => (ball(0.03), place, v.rgba),
        };
        parts.push(Part {
            frame: v.frame,
            mesh,
            transform,
            tool: false,
            rgba,
        });
    }
    (parts, requests)
}

/// Parts drawn from the chain of a robot without visuals, at the size of its reach.
fn chain_parts(model: &RobotModel) -> Vec<Part> {
    let n = model.dof();
    let s = (model.reach() as f32 / 0.86).clamp(0.3, 3.0);
    let radius = |i: usize| [0.085, 0.07, 0.055, 0.045, 0.038, 0.032, 0.03][i.min(6)] * s;
    let mut parts = vec![Part {
        frame: 0,
        mesh: Cylinder::new(radius(0) * 1.5, 0.02 * s).into(),
        transform: Transform::from_xyz(0.0, 0.0, 0.01 * s)
            .with_rotation(Quat::from_rotation_x(std::f32::consts::FRAC_PI_2)),
        tool: false,
        rgba: None,
    }];
    for (i, link) in model.links.iter().enumerate() {
        let frame = i + 1;
        let r = radius(i);
        let axis = v3(&link.axis);
        // To the next joint (or the flange): first along this joint's axis, then across.
        let next = if i + 1 < n {
            v3(&model.links[i + 1].origin.translation.vector)
        } else {
            v3(&model.flange.translation.vector)
        };
        let foot = axis * next.dot(axis);
        parts.extend(segment(frame, Vec3::ZERO, foot, r));
        parts.extend(segment(frame, foot, next, r));
        parts.extend(segment(frame, -axis * r * 1.2, axis * r * 1.2, r * 1.15));
        parts.push(Part {
            frame,
            mesh: ball(r * 1.05),
            transform: Transform::from_translation(foot),
            tool: false,
            rgba: None,
        });
    }
    // A flange on the last link.
    let flange = rpar_schedule::convert::transform_from_pose(&model.flange);
    parts.push(Part {
        frame: n,
        mesh: Cylinder::new(radius(n - 1) * 1.2, 0.012 * s).into(),
        transform: flange
            * Transform::from_rotation(Quat::from_rotation_x(std::f32::consts::FRAC_PI_2)),
        tool: false,
        rgba: None,
    });
    parts
}

/// The robot's parts that need no file, and the mesh files still to read.
pub fn link_geometry(model: &RobotModel) -> (Vec<Part>, Vec<MeshRequest>) {
    let (mut parts, requests) = if model.visuals.is_empty() {
        (chain_parts(model), Vec::new())
    } else {
        visual_parts(model)
    };
    let ee = &model.end_effector;
    let c = rpar_schedule::convert::transform_from_pose(&ee.tool_t_cylinder);
    let len = ee.length as f32;
    parts.push(Part {
        frame: model.tool_frame(),
        mesh: Cylinder::new(ee.radius as f32, len).into(),
        transform: c * Transform::from_xyz(0.0, 0.0, len / 2.0)
            .with_rotation(Quat::from_rotation_x(std::f32::consts::FRAC_PI_2)),
        tool: true,
        rgba: None,
    });
    (parts, requests)
}
