//! `rpar screenshot` renders the default scene offscreen on the CPU, and the robot's pixels sit
//! where FK plus the calibrated projection put them: the camera image is in the background, the
//! tracked camera pose agrees with the synthetic camera's truth, and the link midpoints of the
//! robot land on robot-coloured pixels. A workflow step renders too: the painted CFV of the
//! Fig. 14 scene is drawn where its spheres are; a URDF robot is drawn with its meshes; and the
//! CPU render path draws the picture the full path draws.

use crate::common;

use bevy::asset::RenderAssetUsages;
use bevy::image::{CompressedImageFormats, Image, ImageSampler, ImageType};
use nalgebra::{Matrix4, Point3};
use rpar_core::robot::{Joints, RobotModel};
use serde_json::Value;

/// The renders run one at a time: each uses every core of the CPU rasteriser.
static RENDER: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn render(args: &[&str]) -> (i32, String, String) {
    let _one = RENDER
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    common::run(args)
}

/// Renders `scene` with `extra` arguments into a temporary `tag` folder: the PNG's path, the
/// sidecar JSON and stderr. The render must succeed.
fn shoot(tag: &str, scene: &str, extra: &[&str]) -> (std::path::PathBuf, Value, String) {
    let out = common::tmp(tag, "shot.png");
    let mut args = vec!["screenshot", scene, "--out", out.to_str().expect("path")];
    args.extend_from_slice(extra);
    let (code, _, stderr) = render(&args);
    assert_eq!(code, 0, "{stderr}");
    let side: Value = serde_json::from_str(
        &std::fs::read_to_string(out.with_extension("json")).expect("sidecar"),
    )
    .expect("json");
    (out, side, stderr)
}

fn rows(v: &Value) -> Matrix4<f64> {
    Matrix4::from_fn(|r, c| v[r][c].as_f64().expect("number"))
}

/// Decodes a PNG: width, height and RGBA bytes.
fn decode(path: &std::path::Path) -> (usize, usize, Vec<u8>) {
    let bytes = std::fs::read(path).expect("png");
    let img = Image::from_buffer(
        &bytes,
        ImageType::Extension("png"),
        CompressedImageFormats::NONE,
        true,
        ImageSampler::Default,
        RenderAssetUsages::default(),
    )
    .expect("decode");
    let (w, h) = (img.width() as usize, img.height() as usize);
    (w, h, img.data.expect("pixels"))
}

/// Screen pixel of a base-frame point, through the sidecar's camera, intrinsics and viewport.
fn project(side: &Value, p: &Point3<f64>) -> Option<(i64, i64)> {
    let cam = rows(&side["camera_t_base"]);
    let k: Vec<f64> = (0..4)
        .map(|i| side["intrinsics"][i].as_f64().expect("k"))
        .collect();
    let vp: Vec<f64> = (0..4)
        .map(|i| side["viewport"][i].as_f64().expect("vp"))
        .collect();
    let scale = vp[2] / side["image_size"][0].as_f64().expect("iw");
    let c = cam.transform_point(p);
    if c.z <= 0.0 {
        return None;
    }
    let u = k[0] * c.x / c.z + k[2];
    let v = k[1] * c.y / c.z + k[3];
    let sx = (vp[0] + (u + 0.5) * scale - 0.5).round() as i64;
    let sy = (vp[1] + (v + 0.5) * scale - 0.5).round() as i64;
    (sx >= vp[0] as i64
        && sy >= vp[1] as i64
        && sx < (vp[0] + vp[2]) as i64
        && sy < (vp[1] + vp[3]) as i64)
        .then_some((sx, sy))
}

#[test]
fn the_painted_cfv_is_drawn_where_its_spheres_are() {
    let (out, side, _) = shoot(
        "screenshot-cfv",
        "scenes/pick_place_full.ron",
        &["--step", "paint_cfv", "--frames", "3"],
    );
    assert_eq!(side["step"], "PaintCfv");
    let scene =
        rpar_scene::Scene::load(std::path::Path::new("scenes/pick_place_full.ron")).expect("scene");
    assert_eq!(side["spheres"].as_u64(), Some(scene.cfv.len() as u64));
    let (w, _, data) = decode(&out);
    let pixel = |x: i64, y: i64| {
        let i = (y as usize * w + x as usize) * 4;
        [data[i], data[i + 1], data[i + 2]]
    };
    // The background is grey (r ≈ g ≈ b); the translucent volume tints it blue. Centres
    // behind the robot (which stands in the volume) show the robot instead, warm through the
    // blue.
    let (mut tested, mut blue) = (0, 0);
    for s in scene.cfv.spheres().iter().step_by(7) {
        if let Some((x, y)) = project(&side, &Point3::from(s.center)) {
            let p = pixel(x, y);
            if is_robot(&p) || f64::from(p[0]) > f64::from(p[1]) + 25.0 {
                continue;
            }
            tested += 1;
            blue += usize::from(f64::from(p[2]) > f64::from(p[0]) + 12.0);
        }
    }
    assert!(tested > 40, "{tested}");
    assert!(
        blue as f64 >= 0.9 * tested as f64,
        "{blue} of {tested} sphere centres off the robot on tinted pixels"
    );
    // And a point far outside the volume (on the floor, away from the robot) is not tinted.
    let (x, y) = project(&side, &Point3::new(0.6, 1.0, 0.0)).expect("in view");
    let [r, _, b] = pixel(x, y);
    assert!(f64::from(b) <= f64::from(r) + 12.0, "{r} {b}");
}

/// A pixel of the robot: orange, yellow or red by its state. The camera image is grey and the
/// CFV's blue tint has more green than red, so neither passes.
fn is_robot(px: &[u8]) -> bool {
    let (r, g, b) = (f64::from(px[0]), f64::from(px[1]), f64::from(px[2]));
    r > 50.0 && r > 1.5 * b + 20.0 && r >= g
}

#[test]
fn the_robot_is_drawn_where_fk_and_the_calibration_put_it() {
    let (out, side, stderr) = shoot("screenshot", "scenes/default.ron", &["--frames", "3"]);
    // The robot has reached the probe's first target, far from home, in every run: whatever the
    // frame times, it is not left creeping against a joint limit.
    assert!(!stderr.contains("not settled"), "{stderr}");
    assert_eq!(side["state"]["state"], "tracking", "{}", side["state"]);
    let (w, h, data) = decode(&out);
    assert_eq!(
        [w as u64, h as u64],
        [
            side["size"][0].as_u64().expect("w"),
            side["size"][1].as_u64().expect("h")
        ]
    );
    let pixel = |x: usize, y: usize| &data[(y * w + x) * 4..(y * w + x) * 4 + 4];

    // The tracked camera agrees with the synthetic camera's truth.
    let tracked = rows(&side["camera_t_base"]);
    let truth = rows(&side["true_camera_t_base"]);
    let dt = (tracked.fixed_view::<3, 1>(0, 3) - truth.fixed_view::<3, 1>(0, 3)).norm();
    let dr = tracked.fixed_view::<3, 3>(0, 0).transpose() * truth.fixed_view::<3, 3>(0, 0);
    let angle = ((dr.trace() - 1.0) / 2.0)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees();
    assert!(
        dt < 0.02 && angle < 1.0,
        "tracked camera off by {dt} m, {angle}°"
    );

    // The view is the camera image, not blank: real contrast inside the viewport.
    let vp: Vec<usize> = (0..4)
        .map(|i| side["viewport"][i].as_u64().expect("vp") as usize)
        .collect();
    let mut sum = 0.0;
    let mut sq = 0.0;
    let mut robot_px = 0usize;
    let mut n = 0.0;
    for y in vp[1]..vp[1] + vp[3] {
        for x in vp[0]..vp[0] + vp[2] {
            let p = pixel(x, y);
            let g = f64::from(p[1]);
            sum += g;
            sq += g * g;
            n += 1.0;
            robot_px += usize::from(is_robot(p));
        }
    }
    let mean = sum / n;
    let sd = (sq / n - mean * mean).sqrt();
    assert!(mean > 30.0 && sd > 15.0, "mean {mean} sd {sd}");
    let frac = robot_px as f64 / n;
    assert!(frac > 0.01 && frac < 0.4, "robot covers {frac} of the view");

    // Link midpoints of the robot, by FK, land on robot pixels.
    let robot = RobotModel::load(side["robot"].as_str().expect("robot")).expect("robot");
    let q: Vec<f64> = side["q"]
        .as_array()
        .expect("q")
        .iter()
        .map(|v| v.as_f64().expect("q"))
        .collect();
    let frames = robot.fk_frames(&Joints::from_slice(&q));
    let k: Vec<f64> = (0..4)
        .map(|i| side["intrinsics"][i].as_f64().expect("k"))
        .collect();
    let img_w = side["image_size"][0].as_f64().expect("iw");
    let scale = vp[2] as f64 / img_w;
    let mut tested = 0;
    let mut hits = 0;
    // Each link is drawn from its joint along the joint axis, then across to the next joint.
    let n = robot.dof();
    for i in 1..=n {
        let link = &robot.links[i - 1];
        let next = if i < n {
            robot.links[i].origin.translation.vector
        } else {
            robot.flange.translation.vector
        };
        let foot_local = link.axis * link.axis.dot(&next);
        let f = frames.links[i];
        let o = f.translation.vector;
        let p = (f * Point3::from(foot_local)).coords;
        let e = (f * Point3::from(next)).coords;
        for (a, b) in [(o, p), (p, e)] {
            if (b - a).norm() < 0.05 {
                continue;
            }
            let mid = Point3::from((a + b) / 2.0);
            let c = tracked.transform_point(&mid);
            let u = k[0] * c.x / c.z + k[2];
            let v = k[1] * c.y / c.z + k[3];
            let sx = (vp[0] as f64 + (u + 0.5) * scale - 0.5).round() as i64;
            let sy = (vp[1] as f64 + (v + 0.5) * scale - 0.5).round() as i64;
            tested += 1;
            let hit = (-1..=1).any(|dy| {
                (-1..=1).any(|dx| {
                    let (x, y) = (sx + dx, sy + dy);
                    x >= 0
                        && y >= 0
                        && (x as usize) < w
                        && (y as usize) < h
                        && is_robot(pixel(x as usize, y as usize))
                })
            });
            hits += usize::from(hit);
        }
    }
    assert!(tested >= 3, "{tested}");
    assert_eq!(
        hits, tested,
        "{hits} of {tested} link midpoints on robot pixels"
    );
}

#[test]
fn a_urdf_robot_is_drawn_with_its_meshes_where_fk_puts_its_joints() {
    // The UR5e from its URDF: its visual meshes are read on the compute pool and drawn at FK.
    // Truth is the camera image without any robot (the synthetic bench's background): pixels at
    // the joint centres, which lie inside the joint housings, must differ from it; pixels far
    // from the robot must match it (so the comparison is registered).
    let (out, side, stderr) = shoot("screenshot-urdf", "scenes/ur5e.ron", &["--frames", "3"]);
    assert!(!stderr.contains("not settled"), "{stderr}");
    assert_eq!(side["robot"], "ur5e");
    let scene = rpar_scene::Scene::load(std::path::Path::new("scenes/ur5e.ron")).expect("scene");
    let rpar_scene::CameraConfig::Synthetic(bench) = &scene.file.camera else {
        panic!("a synthetic camera")
    };
    let grey = rpar_tracking::bench::background(bench).expect("background");
    let (w, _, data) = decode(&out);
    let vp: Vec<f64> = (0..4)
        .map(|i| side["viewport"][i].as_f64().expect("vp"))
        .collect();
    let scale = vp[2] / f64::from(bench.width);
    // The view pixel and the background grey at the same camera pixel.
    let compare = |p: &Point3<f64>| -> Option<f64> {
        let (x, y) = project(&side, p)?;
        let u = ((x as f64 + 0.5 - vp[0]) / scale - 0.5).round() as usize;
        let v = ((y as f64 + 0.5 - vp[1]) / scale - 0.5).round() as usize;
        let i = (y as usize * w + x as usize) * 4;
        let view = (f64::from(data[i]) + f64::from(data[i + 1]) + f64::from(data[i + 2])) / 3.0;
        let bg = f64::from(*grey.get(v * bench.width as usize + u)?);
        Some((view - bg).abs())
    };
    let robot = RobotModel::load("ur5e").expect("ur5e");
    let q: Vec<f64> = side["q"]
        .as_array()
        .expect("q")
        .iter()
        .map(|v| v.as_f64().expect("q"))
        .collect();
    let frames = robot.fk_frames(&Joints::from_slice(&q));
    // The shoulder, upper-arm, elbow and first wrist housings: each joint's centre is inside
    // its housing (the tubes between them are offset along the joint axes, as on the real arm;
    // the last wrist joints are beside the probe marker, which differs from the bench too).
    let on_robot: Vec<Point3<f64>> = (1..=4)
        .map(|i| Point3::from(frames.links[i].translation.vector))
        .collect();
    let diffs: Vec<f64> = on_robot.iter().filter_map(&compare).collect();
    assert_eq!(diffs.len(), on_robot.len(), "every joint is in view");
    assert!(
        diffs.iter().all(|d| *d > 20.0),
        "robot pixels differ from the empty bench: {diffs:?}"
    );
    // Points of the mat between its 10 cm grid lines.
    let away = [
        Point3::new(0.85, 0.55, 0.0),
        Point3::new(0.55, 0.65, 0.0),
        Point3::new(0.65, -0.35, 0.0),
        Point3::new(0.15, -0.45, 0.0),
        Point3::new(1.05, 0.15, 0.0),
    ];
    let diffs: Vec<f64> = away.iter().filter_map(&compare).collect();
    assert!(diffs.len() >= 4, "{diffs:?}");
    assert!(
        diffs.iter().all(|d| *d < 12.0),
        "the empty bench matches away from the robot: {diffs:?}"
    );
}

/// The view's pixels inside the viewport: the robot mask and the grey level of each pixel.
fn view_pixels(png: &std::path::Path, side: &Value) -> (Vec<bool>, Vec<f64>) {
    let (w, _, data) = decode(png);
    let vp: Vec<usize> = (0..4)
        .map(|i| side["viewport"][i].as_u64().expect("vp") as usize)
        .collect();
    let (mut robot, mut grey) = (Vec::new(), Vec::new());
    for y in vp[1]..vp[1] + vp[3] {
        for x in vp[0]..vp[0] + vp[2] {
            let p = &data[(y * w + x) * 4..(y * w + x) * 4 + 4];
            robot.push(is_robot(p));
            grey.push(f64::from(p[1]));
        }
    }
    (robot, grey)
}

/// The CPU path (no multisampling, lite shading) draws the picture the full path draws: the
/// robot on the same pixels, up to its edges, and the same camera image around it; each
/// sidecar says which path drew it.
#[test]
fn the_cpu_path_draws_the_picture_the_full_path_draws() {
    // The Fig. 14 scene: its robot stands at the task's start (the probe does not drive it),
    // inside the translucent CFV.
    let scene = "scenes/pick_place_full.ron";
    let args = |path| ["--frames", "3", "--render", path];
    let (cpu_png, cpu, _) = shoot("screenshot-cpu", scene, &args("cpu"));
    let (full_png, full, _) = shoot("screenshot-full", scene, &args("full"));
    assert_eq!(cpu["render"], "cpu");
    assert_eq!(full["render"], "full");
    assert_eq!(cpu["viewport"], full["viewport"]);
    let q = |s: &Value| -> Vec<f64> {
        s["q"]
            .as_array()
            .expect("q")
            .iter()
            .map(|v| v.as_f64().expect("q"))
            .collect()
    };
    let dq = q(&cpu)
        .iter()
        .zip(q(&full))
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        dq < 1e-9,
        "the robot stands differently in the two runs: {dq} rad"
    );
    let (cpu_robot, cpu_grey) = view_pixels(&cpu_png, &cpu);
    let (full_robot, full_grey) = view_pixels(&full_png, &full);
    let both = cpu_robot
        .iter()
        .zip(&full_robot)
        .filter(|(a, b)| **a && **b)
        .count();
    let either = cpu_robot
        .iter()
        .zip(&full_robot)
        .filter(|(a, b)| **a || **b)
        .count();
    assert!(either > 5000, "{either} robot pixels");
    let iou = both as f64 / either as f64;
    // Multisampled edges and the two shadings of the robot through the tinted volume differ
    // on a thin rim.
    assert!(iou > 0.85, "the robot masks overlap by {iou:.3} only");
    // Away from the robot both show the camera image (its noise differs frame to frame).
    let (mut sum, mut n) = (0.0, 0.0);
    for i in 0..cpu_grey.len() {
        if !cpu_robot[i] && !full_robot[i] {
            sum += (cpu_grey[i] - full_grey[i]).abs();
            n += 1.0;
        }
    }
    let mean = sum / n;
    assert!(
        mean < 4.0,
        "the camera image differs by {mean:.2} grey levels on average"
    );
}
