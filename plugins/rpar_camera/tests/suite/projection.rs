//! The AR camera's projection against OpenCV: a point in the base frame lands on the pixel
//! `cv::projectPoints` gives for the same intrinsics and `camera_T_base`, and the background
//! quad covers the image exactly.

use bevy::camera::CameraProjection;
use bevy::prelude::*;
use opencv::calib3d;
use opencv::core::{Mat, Point3d, Vector};
use opencv::prelude::*;
use rpar_camera::projection::world_to_pixel;
use rpar_camera::{IntrinsicProjection, Intrinsics, background_mesh};
use rpar_core::pose::Pose;
use rpar_core::rng::SplitMix64;
use rpar_core::tracking::rvec_from_rotation;
use rpar_scene::SyntheticBench;
use rpar_schedule::convert::camera_transform;

fn intrinsics(b: &SyntheticBench) -> Intrinsics {
    Intrinsics {
        fx: b.fx,
        fy: b.fy,
        cx: b.cx,
        cy: b.cy,
        width: b.width,
        height: b.height,
    }
}

fn bench(eye: [f64; 3], target: [f64; 3]) -> SyntheticBench {
    SyntheticBench {
        width: 800,
        height: 600,
        fx: 710.0,
        fy: 690.0,
        cx: 410.3,
        cy: 288.9,
        eye,
        target,
        ..SyntheticBench::default()
    }
}

fn opencv_project(k: &Intrinsics, camera_t_base: &Pose, points: &[[f64; 3]]) -> Vec<[f64; 2]> {
    let obj: Vector<Point3d> = points
        .iter()
        .map(|p| Point3d::new(p[0], p[1], p[2]))
        .collect();
    let rv = rvec_from_rotation(&camera_t_base.rotation);
    let tv = camera_t_base.translation.vector;
    let rvec = Mat::from_slice(&rv)
        .expect("rvec")
        .try_clone()
        .expect("clone");
    let tvec = Mat::from_slice(&[tv.x, tv.y, tv.z])
        .expect("tvec")
        .try_clone()
        .expect("clone");
    let kmat =
        Mat::from_slice_2d(&[[k.fx, 0.0, k.cx], [0.0, k.fy, k.cy], [0.0, 0.0, 1.0]]).expect("K");
    let dist = Mat::from_slice(&[0.0f64; 5])
        .expect("dist")
        .try_clone()
        .expect("clone");
    let mut out: Vector<opencv::core::Point2d> = Vector::new();
    calib3d::project_points_def(&obj, &rvec, &tvec, &kmat, &dist, &mut out).expect("projectPoints");
    out.iter().map(|p| [p.x, p.y]).collect()
}

#[test]
fn base_frame_points_land_where_opencv_projects_them() {
    let mut rng = SplitMix64::new(5);
    let mut worst: f64 = 0.0;
    for (eye, target) in [
        ([1.2, -0.8, 0.9], [0.1, 0.0, 0.2]),
        ([-0.4, 1.5, 0.6], [0.0, 0.1, 0.3]),
        ([0.2, 0.1, 2.0], [0.0, 0.0, 0.0]),
    ] {
        let b = bench(eye, target);
        let k = intrinsics(&b);
        let base_t_cam = b.base_t_camera().expect("pose");
        let cam_t_base = base_t_cam.inverse();
        let proj = IntrinsicProjection::new(k);
        let gt = GlobalTransform::from(camera_transform(&base_t_cam));
        let points: Vec<[f64; 3]> = (0..200)
            .map(|_| {
                [
                    rng.range(-0.5, 0.8),
                    rng.range(-0.6, 0.6),
                    rng.range(0.0, 0.9),
                ]
            })
            .collect();
        let cv = opencv_project(&k, &cam_t_base, &points);
        for (p, c) in points.iter().zip(&cv) {
            let w = Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32);
            let px = world_to_pixel(&proj, &gt, w).expect("in front");
            let e = ((px[0] - c[0]).powi(2) + (px[1] - c[1]).powi(2)).sqrt();
            worst = worst.max(e);
        }
    }
    assert!(worst < 0.02, "worst {worst} px");
}

#[test]
fn the_background_quad_covers_the_image_exactly() {
    let b = bench([1.0, -1.0, 1.0], [0.0, 0.0, 0.0]);
    let k = intrinsics(&b);
    let proj = IntrinsicProjection::new(k);
    let cam = Transform::from_xyz(0.3, -0.2, 0.5).looking_at(Vec3::ZERO, Vec3::Z);
    let gt = GlobalTransform::from(cam);
    let mesh = background_mesh(&k, 40.0);
    let Some(bevy::mesh::VertexAttributeValues::Float32x3(pos)) =
        mesh.attribute(Mesh::ATTRIBUTE_POSITION)
    else {
        panic!("positions");
    };
    let (w, h) = (f64::from(k.width), f64::from(k.height));
    let expect = [
        [-0.5, -0.5],
        [w - 0.5, -0.5],
        [w - 0.5, h - 0.5],
        [-0.5, h - 0.5],
    ];
    for (p, e) in pos.iter().zip(expect) {
        let world = gt.transform_point(Vec3::from(*p));
        let px = world_to_pixel(&proj, &gt, world).expect("in front");
        assert!(
            (px[0] - e[0]).abs() < 0.01 && (px[1] - e[1]).abs() < 0.01,
            "{px:?} vs {e:?}"
        );
    }
    // The clip matrix is a valid reversed-z perspective: depth decreases with distance.
    let m = proj.get_clip_from_view();
    let near = m * Vec4::new(0.0, 0.0, -1.0, 1.0);
    let far = m * Vec4::new(0.0, 0.0, -10.0, 1.0);
    assert!(near.z / near.w > far.z / far.w);
}
