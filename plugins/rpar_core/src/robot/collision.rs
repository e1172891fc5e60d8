//! Collision geometry of a URDF link as critical parts of the CFV check (§3.2: "links of
//! choice"): boxes, cylinders and spheres as they are, and a mesh bounded conservatively by the
//! box in its own frame that holds every vertex (the mesh lies in the convex hull of its
//! vertices, which that box contains).

use std::path::{Path, PathBuf};

use super::urdf::LoadOptions;
use super::{CriticalPart, RobotModel};
use crate::cfv::Shape;
use crate::pose::{self, Pose};

/// Why a mesh or a link's collision geometry cannot be used: the file, the link and what was
/// expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MeshError {
    /// The mesh file cannot be read.
    #[error("{path}: cannot read mesh: {message} (expected an STL, COLLADA or OBJ file)")]
    Read {
        /// The mesh file.
        path: PathBuf,
        /// The reader's message.
        message: String,
    },
    /// The mesh file holds nothing to draw or bound.
    #[error("{path}: the mesh has no {what}; expected at least one")]
    Empty {
        /// The mesh file.
        path: PathBuf,
        /// `vertices` or `triangles`.
        what: &'static str,
    },
    /// The robot's URDF cannot be read again for its collision elements.
    #[error("{path}: {message}")]
    Urdf {
        /// The URDF file.
        path: PathBuf,
        /// The reader's message.
        message: String,
    },
    /// A link named as a collision part is not usable.
    #[error("{path}: link '{link}': {message}")]
    Link {
        /// The URDF file.
        path: PathBuf,
        /// The link.
        link: String,
        /// What is wrong and what was expected.
        message: String,
    },
}

/// The vertices of a mesh file (STL, COLLADA or OBJ), scaled.
pub fn mesh_vertices(path: &Path, scale: [f64; 3]) -> Result<Vec<[f64; 3]>, MeshError> {
    let scene = read(path)?;
    let v: Vec<[f64; 3]> = scene
        .meshes
        .iter()
        .flat_map(|m| m.vertices.iter())
        .map(|p| {
            [
                p[0] as f64 * scale[0],
                p[1] as f64 * scale[1],
                p[2] as f64 * scale[2],
            ]
        })
        .collect();
    if v.is_empty() {
        return Err(MeshError::Empty {
            path: path.to_path_buf(),
            what: "vertices",
        });
    }
    Ok(v)
}

fn read(path: &Path) -> Result<mesh_loader::Scene, MeshError> {
    mesh_loader::Loader::default()
        .load(path)
        .map_err(|e| MeshError::Read {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
}

/// The smallest box in the mesh's frame that holds every vertex: its centre and half extents.
/// The `f32` vertices of the file are widened by one part in 10⁶ so that rounding cannot put a
/// vertex outside.
pub fn bounding_box(vertices: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for v in vertices {
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    let centre = std::array::from_fn(|k| 0.5 * (lo[k] + hi[k]));
    let half = std::array::from_fn(|k| 0.5 * (hi[k] - lo[k]) * (1.0 + 1e-6) + 1e-9);
    (centre, half)
}

/// The critical parts from the collision elements of `link`.
pub(super) fn parts_of(
    urdf_text: &str,
    urdf_path: &Path,
    opts: &LoadOptions,
    model: &RobotModel,
    link: &str,
) -> Result<Vec<CriticalPart>, MeshError> {
    let link_err = |message: String| MeshError::Link {
        path: urdf_path.to_path_buf(),
        link: link.to_string(),
        message,
    };
    let robot = urdf_rs::read_from_string(&super::urdf::declared(urdf_text)).map_err(|e| {
        MeshError::Urdf {
            path: urdf_path.to_path_buf(),
            message: e.to_string(),
        }
    })?;
    let l = robot
        .links
        .iter()
        .find(|l| l.name == link)
        .ok_or_else(|| link_err("no such link; expected one of the URDF's links".into()))?;
    let (frame, t) = super::urdf::frame_of(model, link).ok_or_else(|| {
        link_err("not attached to the chain; expected a link of the base → tip chain".into())
    })?;
    if l.collision.is_empty() {
        return Err(link_err(
            "no <collision> geometry; expected at least one <collision> element".into(),
        ));
    }
    let base = urdf_path.parent().unwrap_or(Path::new("."));
    let mut out = Vec::new();
    for (k, c) in l.collision.iter().enumerate() {
        let origin = t * pose::from_xyz_rpy(c.origin.xyz.0, c.origin.rpy.0);
        let name = format!("{link}#{k}");
        let (shape, offset) = match &c.geometry {
            urdf_rs::Geometry::Box { size } => (
                Shape::Cuboid {
                    half: size.0.map(|s| 0.5 * s),
                },
                origin,
            ),
            urdf_rs::Geometry::Cylinder { radius, length } => (
                // URDF cylinders are centred; rpar's start at z = 0.
                Shape::Cylinder {
                    radius: *radius,
                    length: *length,
                },
                origin * pose::from_xyz_rpy([0.0, 0.0, -0.5 * length], [0.0; 3]),
            ),
            urdf_rs::Geometry::Capsule { radius, length } => (
                Shape::Capsule {
                    radius: *radius,
                    length: *length,
                },
                origin * pose::from_xyz_rpy([0.0, 0.0, -0.5 * length], [0.0; 3]),
            ),
            urdf_rs::Geometry::Sphere { radius } => (Shape::Ball { radius: *radius }, origin),
            urdf_rs::Geometry::Mesh { filename, scale } => {
                let path = opts.packages.resolve(filename, base).ok_or_else(|| {
                    link_err(format!(
                        "collision mesh '{filename}' not found; expected a file beside the \
                         URDF or under a --package-path"
                    ))
                })?;
                let v = mesh_vertices(&path, scale.map(|s| s.0).unwrap_or([1.0; 3]))?;
                let (centre, half) = bounding_box(&v);
                (
                    Shape::Cuboid { half },
                    origin * pose::from_xyz_rpy(centre, [0.0; 3]),
                )
            }
        };
        if !shape.is_valid() {
            return Err(link_err(format!(
                "collision {k} has zero size; expected positive dimensions"
            )));
        }
        out.push(CriticalPart {
            name,
            frame,
            shape,
            offset,
        });
    }
    let _: Pose = Pose::identity();
    Ok(out)
}

/// A triangle mesh read from a file, for drawing: positions (scaled), per-vertex normals, the
/// diffuse colour of each vertex's sub-mesh (files such as the Panda's COLLADA meshes hold
/// several materials), and triangle indices. Normals missing from the file are computed from
/// the faces.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Triangles {
    /// Vertex positions (m).
    pub positions: Vec<[f32; 3]>,
    /// Unit vertex normals.
    pub normals: Vec<[f32; 3]>,
    /// Three indices per triangle.
    pub indices: Vec<u32>,
    /// The diffuse colour (sRGB, RGBA) of each vertex, when the file gives any colour; sub-meshes
    /// without one are light grey.
    pub colors: Option<Vec<[f32; 4]>>,
}

/// Reads a mesh file (STL, COLLADA or OBJ) as one triangle mesh.
pub fn triangles(path: &Path, scale: [f64; 3]) -> Result<Triangles, MeshError> {
    let scene = read(path)?;
    let mut out = Triangles::default();
    let s = scale.map(|v| v as f32);
    let mut colors: Vec<[f32; 4]> = Vec::new();
    let coloured = scene.materials.iter().any(|m| m.color.diffuse.is_some());
    for (k, m) in scene.meshes.iter().enumerate() {
        let base = out.positions.len() as u32;
        out.positions.extend(
            m.vertices
                .iter()
                .map(|p| [p[0] * s[0], p[1] * s[1], p[2] * s[2]]),
        );
        let mut normals = vec![[0.0f32; 3]; m.vertices.len()];
        let given = m.normals.len() == m.vertices.len();
        for f in &m.faces {
            out.indices.extend(f.iter().map(|i| base + i));
            if !given {
                let [a, b, c] = f.map(|i| nalgebra::Vector3::from(m.vertices[i as usize]));
                let n = (b - a).cross(&(c - a));
                for i in f {
                    let v = &mut normals[*i as usize];
                    for (x, y) in v.iter_mut().zip(n.iter()) {
                        *x += *y;
                    }
                }
            }
        }
        if given {
            normals.clone_from(&m.normals);
        }
        out.normals.extend(normals.into_iter().map(|n| {
            let v = nalgebra::Vector3::from(n);
            let len = v.norm();
            if len > 0.0 {
                (v / len).into()
            } else {
                [0.0, 0.0, 1.0]
            }
        }));
        let diffuse = scene
            .materials
            .get(k)
            .and_then(|m| m.color.diffuse)
            .unwrap_or([0.8, 0.8, 0.8, 1.0]);
        colors.extend(std::iter::repeat_n(diffuse, m.vertices.len()));
    }
    if coloured {
        out.colors = Some(colors);
    }
    if out.indices.is_empty() {
        return Err(MeshError::Empty {
            path: path.to_path_buf(),
            what: "triangles",
        });
    }
    Ok(out)
}
