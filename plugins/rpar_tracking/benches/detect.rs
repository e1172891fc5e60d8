//! Criterion benchmarks of detection plus pose on synthetic frames at 640×480 and 1280×720
//! (two markers in view: the base and the probe); and the camera worker's detection on the
//! default scene's bench (`scenes/default.ron`, a cutting mat behind the markers): the whole
//! frame with the classic and the ArUco3 detector, and the previous frame's marker windows.

use std::hint::black_box;

use opencv::prelude::MatTraitConst;

use criterion::{Criterion, criterion_group, criterion_main};
use rpar_tracking::FrameSource;
use rpar_tracking::detect::{Detector, marker_pose};
use rpar_tracking::synthetic::{Keyframe, SyntheticCamera, SyntheticMarker, SyntheticScene};

fn scene(w: u32, h: u32, f: f64) -> SyntheticScene {
    let key = |x: f64, z: f64, roll: f64| {
        vec![Keyframe {
            t: 0.0,
            xyz: [x, 0.03, z],
            rpy_deg: [roll, 10.0, 20.0],
        }]
    };
    SyntheticScene {
        width: w,
        height: h,
        fx: f,
        fy: f,
        cx: f64::from(w) / 2.0 - 0.5,
        cy: f64::from(h) / 2.0 - 0.5,
        dist: vec![0.02, -0.05, 0.0, 0.0, 0.0],
        fps: 30.0,
        frames: 1,
        dictionary: "DICT_4X4_50".into(),
        noise: 2.0,
        blur: 0.6,
        background: 110,
        background_image: None,
        seed: 1,
        markers: vec![
            SyntheticMarker {
                id: 0,
                size: 0.08,
                keyframes: key(-0.05, 0.5, 200.0),
                quiet: None,
            },
            SyntheticMarker {
                id: 1,
                size: 0.05,
                keyframes: key(0.08, 0.45, 170.0),
                quiet: None,
            },
        ],
        charuco: None,
        occluders: Vec::new(),
    }
}

fn bench(c: &mut Criterion) {
    for (w, h, f) in [(640u32, 480u32, 600.0), (1280, 720, 1000.0)] {
        let Ok(mut cam) = SyntheticCamera::new(scene(w, h, f)) else {
            return;
        };
        let calib = cam.calibration().clone();
        let Ok(Some(frame)) = cam.next_frame() else {
            return;
        };
        let Ok(det) = Detector::new("DICT_4X4_50") else {
            return;
        };
        let n = det.detect(&frame.image).map(|d| d.len()).unwrap_or(0);
        assert_eq!(n, 2, "both markers detected at {w}×{h}");
        c.bench_function(&format!("detect_and_pose/{w}x{h}"), |b| {
            b.iter(|| {
                let d = det.detect(black_box(&frame.image)).unwrap_or_default();
                let poses: Vec<_> = d
                    .iter()
                    .filter_map(|m| {
                        marker_pose(m, if m.id == 0 { 0.08 } else { 0.05 }, &calib, None).ok()
                    })
                    .collect();
                black_box(poses.len())
            });
        });
    }
}

/// A scene of `scenes/` with a synthetic bench: the scene, its camera, its first frame and the
/// camera's calibration.
fn first_frame(
    name: &str,
) -> Option<(
    rpar_scene::Scene,
    rpar_tracking::synthetic::SyntheticCamera,
    rpar_tracking::Frame,
    rpar_tracking::Calibration,
)> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .join(name);
    let scene = rpar_scene::Scene::load(&path).ok()?;
    let rpar_scene::CameraConfig::Synthetic(bench) = &scene.file.camera else {
        return None;
    };
    let mut cam = rpar_tracking::bench::camera(bench, &scene.map).ok()?;
    let frame = cam.next_frame().ok()??;
    let calib = rpar_tracking::bench::calibration(bench);
    Some((scene, cam, frame, calib))
}

fn default_scene(c: &mut Criterion) {
    let Some((scene, mut cam, mut frame, calib)) = first_frame("default.ron") else {
        return;
    };
    let Ok(classic) = Detector::new(&scene.map.dictionary) else {
        return;
    };
    let found = classic.detect(&frame.image).unwrap_or_default();
    let side = |d: &rpar_tracking::detect::Detection| {
        let c = d.corners;
        ((c[0][0] - c[1][0]).hypot(c[0][1] - c[1][1]))
            .min((c[1][0] - c[2][0]).hypot(c[1][1] - c[2][1]))
    };
    let smallest = found.iter().map(side).fold(f64::INFINITY, f64::min);
    eprintln!(
        "default scene: {} markers, smallest side {smallest:.1} px",
        found.len()
    );
    let mut g = c.benchmark_group("default_scene_640x480");
    // What the camera worker spends making a frame of the synthetic bench, noise and blur
    // included (the mouse probe's camera when there is no real one).
    let mut t = 0.0;
    g.bench_function("synthetic_frame", |b| {
        b.iter(|| {
            t += 1.0 / 30.0;
            black_box(cam.render(black_box(t)).map(|m| m.rows()))
        });
    });
    g.bench_function("detect_whole_frame_classic", |b| {
        b.iter(|| black_box(classic.detect(black_box(&frame.image)).map(|d| d.len())));
    });
    for min_px in [16.0, 32.0] {
        let Ok(a3) = Detector::aruco3(&scene.map.dictionary, min_px, calib.width.max(calib.height))
        else {
            return;
        };
        let n = a3.detect(&frame.image).map(|d| d.len()).unwrap_or(0);
        eprintln!("aruco3 with markers from {min_px} px: {n} found");
        g.bench_function(format!("detect_whole_frame_aruco3_{min_px}px"), |b| {
            b.iter(|| black_box(a3.detect(black_box(&frame.image)).map(|d| d.len())));
        });
    }
    processors(&mut g, &calib, &scene.map, &mut frame);
    g.finish();
}

/// The frame processor on one frame at 30 fps of video time: searching the previous windows
/// first, and the whole frame every frame.
fn processors(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    calib: &rpar_tracking::Calibration,
    map: &rpar_core::tracking::MarkerMap,
    frame: &mut rpar_tracking::Frame,
) {
    use rpar_tracking::feed::Processor;
    for windows in [false, true] {
        let Ok(mut p) = Processor::new(calib.clone(), map.clone(), false) else {
            return;
        };
        p.set_windows(windows);
        let _ = p.process(0, frame);
        let mut i = 0;
        g.bench_function(
            if windows {
                "processor_windows"
            } else {
                "processor_whole_frame"
            },
            |b| {
                b.iter(|| {
                    i += 1;
                    // Frames at 30 fps of video time, for the full-frame search's clock.
                    frame.time = i as f64 / 30.0;
                    black_box(p.process(i, frame).map(|f| f.observations.len()))
                });
            },
        );
        eprintln!(
            "windows {windows}: {} of {} frames searched whole",
            p.full_searches(),
            i + 1
        );
    }
}

/// The base as a board (`scenes/board_base.ron`, twelve markers, half of them under the hand in
/// its first frame), and one board pose from 23 markers of the ArUco library's real photograph.
fn board_scene(c: &mut Criterion) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let Some((scene, _, mut frame, calib)) = first_frame("board_base.ron") else {
        return;
    };
    let mut g = c.benchmark_group("board_scene_640x480");
    processors(&mut g, &calib, &scene.map, &mut frame);
    let data = root.join("tests/data/boards/aruco_board_24");
    let (Ok(img), Ok(file)) = (
        opencv::imgcodecs::imread(
            data.join("image-test.png").to_string_lossy().into_owned(),
            opencv::imgcodecs::IMREAD_GRAYSCALE,
        ),
        rpar_tracking::calib::CalibrationFile::load(&data.join("intrinsics.yml")),
    ) else {
        return;
    };
    let Ok(calib) = file.sized(640, 480) else {
        return;
    };
    let mut spec = rpar_core::tracking::BoardSpec {
        id: 1000,
        role: rpar_core::tracking::MarkerRole::Base,
        layout: rpar_core::tracking::BoardLayout::File("board_meters.yml".into()),
        origin: None,
        tip: None,
    };
    if spec.read_files(&data, "board").is_err() {
        return;
    }
    let (Ok(geometry), Ok(detector)) =
        (spec.geometry("board"), Detector::new("DICT_ARUCO_ORIGINAL"))
    else {
        return;
    };
    let dets = detector.detect(&img).unwrap_or_default();
    g.bench_function("board_pose_real_24", |b| {
        b.iter(|| {
            black_box(rpar_tracking::board::board_pose(
                &geometry,
                black_box(&dets),
                &calib,
                None,
            ))
        });
    });
    g.finish();
}

criterion_group!(benches, bench, default_scene, board_scene);
criterion_main!(benches);
