//! The 3D camera's projection from calibrated pinhole intrinsics, so a point in the base frame
//! lands on the pixel where OpenCV's `projectPoints` (without distortion) puts it. The camera
//! image is undistorted before it is drawn, so overlay and image agree.

use bevy::camera::{CameraProjection, SubCameraView};
use bevy::math::{Mat4, Vec3A, Vec4};
use bevy::prelude::*;

/// Pinhole intrinsics of the image the view shows (px), with the image size.
#[derive(Clone, Copy, Debug, PartialEq, Resource)]
pub struct Intrinsics {
    /// Focal length in x (px).
    pub fx: f64,
    /// Focal length in y (px).
    pub fy: f64,
    /// Principal point x (px, OpenCV convention: pixel centres at integers).
    pub cx: f64,
    /// Principal point y (px).
    pub cy: f64,
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
}

impl Intrinsics {
    /// From a calibration's pinhole model.
    pub fn from_pinhole(c: &rpar_core::camera::Pinhole) -> Self {
        Self {
            fx: c.fx,
            fy: c.fy,
            cx: c.cx,
            cy: c.cy,
            width: c.width,
            height: c.height,
        }
    }

    /// The pixel of a point in OpenCV camera coordinates (z forward), or `None` behind the camera.
    pub fn project_cv(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        (p[2] > 1e-9).then(|| {
            [
                self.fx * p[0] / p[2] + self.cx,
                self.fy * p[1] / p[2] + self.cy,
            ]
        })
    }

    /// The OpenCV camera-frame point at `depth` (m, along z) seen at pixel `(u, v)`.
    pub fn unproject_cv(&self, u: f64, v: f64, depth: f64) -> [f64; 3] {
        [
            (u - self.cx) / self.fx * depth,
            (v - self.cy) / self.fy * depth,
            depth,
        ]
    }
}

/// A Bevy camera projection built from [`Intrinsics`].
#[derive(Clone, Copy, Debug, Component)]
pub struct IntrinsicProjection {
    /// The intrinsics.
    pub intrinsics: Intrinsics,
    /// Near plane (m).
    pub near: f32,
    /// Far plane used for culling and shadows (m); depth itself is reversed-infinite.
    pub far: f32,
}

impl IntrinsicProjection {
    /// A projection with a 2 cm near plane and 50 m far plane.
    pub fn new(intrinsics: Intrinsics) -> Self {
        Self {
            intrinsics,
            near: 0.02,
            far: 50.0,
        }
    }

    /// The view-plane rectangle `(left, right, bottom, top)` at unit distance, in Bevy view
    /// coordinates. OpenCV pixel centres are integers, so the image spans −0.5 … w − 0.5.
    fn extents(&self) -> (f32, f32, f32, f32) {
        let k = &self.intrinsics;
        let (w, h) = (f64::from(k.width), f64::from(k.height));
        let left = (-0.5 - k.cx) / k.fx;
        let right = (w - 0.5 - k.cx) / k.fx;
        let top = (k.cy + 0.5) / k.fy;
        let bottom = -(h - 0.5 - k.cy) / k.fy;
        (left as f32, right as f32, bottom as f32, top as f32)
    }

    fn matrix_for(&self, l: f32, r: f32, b: f32, t: f32) -> Mat4 {
        // Reversed-z infinite perspective (as Bevy's own) for an off-centre frustum.
        Mat4::from_cols(
            Vec4::new(2.0 / (r - l), 0.0, 0.0, 0.0),
            Vec4::new(0.0, 2.0 / (t - b), 0.0, 0.0),
            Vec4::new((r + l) / (r - l), (t + b) / (t - b), 0.0, -1.0),
            Vec4::new(0.0, 0.0, self.near, 0.0),
        )
    }
}

impl CameraProjection for IntrinsicProjection {
    fn get_clip_from_view(&self) -> Mat4 {
        let (l, r, b, t) = self.extents();
        self.matrix_for(l, r, b, t)
    }

    fn get_clip_from_view_for_sub(&self, sub: &SubCameraView) -> Mat4 {
        let (l, r, b, t) = self.extents();
        let (fw, fh) = (sub.full_size.x as f32, sub.full_size.y as f32);
        let (ox, oy) = (sub.offset.x, sub.offset.y);
        let (sw, sh) = (sub.size.x as f32, sub.size.y as f32);
        let l2 = l + (r - l) * ox / fw;
        let r2 = l + (r - l) * (ox + sw) / fw;
        let t2 = t - (t - b) * oy / fh;
        let b2 = t - (t - b) * (oy + sh) / fh;
        self.matrix_for(l2, r2, b2, t2)
    }

    fn update(&mut self, _width: f32, _height: f32) {
        // The image defines the projection; a window of another size scales it.
    }

    fn far(&self) -> f32 {
        self.far
    }

    fn get_frustum_corners(&self, z_near: f32, z_far: f32) -> [Vec3A; 8] {
        let (l, r, b, t) = self.extents();
        let (n, f) = (z_near.abs(), z_far.abs());
        [
            Vec3A::new(r * n, b * n, z_near),
            Vec3A::new(r * n, t * n, z_near),
            Vec3A::new(l * n, t * n, z_near),
            Vec3A::new(l * n, b * n, z_near),
            Vec3A::new(r * f, b * f, z_far),
            Vec3A::new(r * f, t * f, z_far),
            Vec3A::new(l * f, t * f, z_far),
            Vec3A::new(l * f, b * f, z_far),
        ]
    }
}

/// The pixel `(u, v)` (OpenCV convention) where a world point lands in a view of `camera`
/// (its global transform) through `projection`; `None` behind the camera.
pub fn world_to_pixel(
    projection: &IntrinsicProjection,
    camera: &GlobalTransform,
    world: Vec3,
) -> Option<[f64; 2]> {
    let clip =
        projection.get_clip_from_view() * Mat4::from(camera.affine().inverse()) * world.extend(1.0);
    if clip.w <= 1e-9 {
        return None;
    }
    let (nx, ny) = (f64::from(clip.x / clip.w), f64::from(clip.y / clip.w));
    let k = &projection.intrinsics;
    let (w, h) = (f64::from(k.width), f64::from(k.height));
    Some([(nx + 1.0) * 0.5 * w - 0.5, (1.0 - ny) * 0.5 * h - 0.5])
}
