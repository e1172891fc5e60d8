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

/// The reason a benchmark cannot run, as its panic.
fn must<T, E: std::fmt::Display>(what: &str, r: Result<T, E>) -> T {
    r.unwrap_or_else(|e| panic!("{what}: {e}"))
}

fn bench(c: &mut Criterion) {
    for (w, h, f) in [(640u32, 480u32, 600.0), (1280, 720, 1000.0)] {
        let mut cam = must("the synthetic camera", SyntheticCamera::new(scene(w, h, f)));
        let calib = cam.calibration().clone();
        let frame = must("a synthetic frame", cam.next_frame()).expect("the camera's first frame");
        let det = must("the DICT_4X4_50 detector", Detector::new("DICT_4X4_50"));
        let poses = |image: &opencv::core::Mat| -> usize {
            let d = must("detection", det.detect(image));
            let posed: Vec<_> = d
                .iter()
                .map(|m| {
                    must(
                        "a marker's pose",
                        marker_pose(m, if m.id == 0 { 0.08 } else { 0.05 }, &calib, None),
                    )
                })
                .collect();
            posed.len()
        };
        assert_eq!(poses(&frame.image), 2, "both markers posed at {w}×{h}");
        c.bench_function(&format!("detect_and_pose/{w}x{h}"), |b| {
            b.iter(|| black_box(poses(black_box(&frame.image))));
        });
    }
}

/// A scene of `scenes/` with a synthetic bench: the scene, its camera, its first frame and the
/// camera's calibration.
fn first_frame(
    name: &str,
) -> (
    rpar_scene::Scene,
    rpar_tracking::synthetic::SyntheticCamera,
    rpar_tracking::Frame,
    rpar_tracking::Calibration,
) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .join(name);
    let scene = must(name, rpar_scene::Scene::load(&path));
    let rpar_scene::CameraConfig::Synthetic(bench) = &scene.file.camera else {
        panic!("{name}: the benchmark needs a synthetic camera");
    };
    let mut cam = must(name, rpar_tracking::bench::camera(bench, &scene.map));
    let frame = must(name, cam.next_frame()).unwrap_or_else(|| panic!("{name}: no first frame"));
    let calib = rpar_tracking::bench::calibration(bench);
    (scene, cam, frame, calib)
}

fn default_scene(c: &mut Criterion) {
    let (scene, mut cam, mut frame, calib) = first_frame("default.ron");
    let classic = must("the scene's detector", Detector::new(&scene.map.dictionary));
    let found = must("detection", classic.detect(&frame.image));
    assert!(
        found.len() >= 2,
        "the default scene shows {} markers: not its base and probe",
        found.len()
    );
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
            black_box(must("a synthetic frame", cam.render(black_box(t))).rows())
        });
    });
    g.bench_function("detect_whole_frame_classic", |b| {
        b.iter(|| black_box(must("detection", classic.detect(black_box(&frame.image))).len()));
    });
    for min_px in [16.0, 32.0] {
        let a3 = must(
            "the ArUco 3 detector",
            Detector::aruco3(&scene.map.dictionary, min_px, calib.width.max(calib.height)),
        );
        let n = must("detection", a3.detect(&frame.image)).len();
        eprintln!("aruco3 with markers from {min_px} px: {n} found");
        assert!(n > 0, "aruco3 from {min_px} px finds no marker");
        g.bench_function(format!("detect_whole_frame_aruco3_{min_px}px"), |b| {
            b.iter(|| black_box(must("detection", a3.detect(black_box(&frame.image))).len()));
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
        let mut p = must(
            "the frame processor",
            Processor::new(calib.clone(), map.clone(), false),
        );
        p.set_windows(windows);
        let first = must("the first frame's processing", p.process(0, frame));
        assert!(
            !first.observations.is_empty(),
            "the first frame sees nothing"
        );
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
                    black_box(must("processing", p.process(i, frame)).observations.len())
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
    let (scene, _, mut frame, calib) = first_frame("board_base.ron");
    let mut g = c.benchmark_group("board_scene_640x480");
    processors(&mut g, &calib, &scene.map, &mut frame);
    let data = root.join("tests/data/boards/aruco_board_24");
    let img = must(
        "image-test.png",
        opencv::imgcodecs::imread(
            data.join("image-test.png").to_string_lossy().into_owned(),
            opencv::imgcodecs::IMREAD_GRAYSCALE,
        ),
    );
    let file = must(
        "intrinsics.yml",
        rpar_tracking::calib::CalibrationFile::load(&data.join("intrinsics.yml")),
    );
    let calib = must("intrinsics.yml at 640×480", file.sized(640, 480));
    let mut spec = rpar_core::tracking::BoardSpec {
        id: 1000,
        role: rpar_core::tracking::MarkerRole::Base,
        layout: rpar_core::tracking::BoardLayout::File("board_meters.yml".into()),
        origin: None,
        tip: None,
    };
    must("board_meters.yml", spec.read_files(&data, "board"));
    let geometry = must("the board's geometry", spec.geometry("board"));
    let detector = must(
        "the DICT_ARUCO_ORIGINAL detector",
        Detector::new("DICT_ARUCO_ORIGINAL"),
    );
    let dets = must("detection", detector.detect(&img));
    assert!(
        dets.len() >= 20,
        "{} of the photograph's 24 markers",
        dets.len()
    );
    let pose = || {
        rpar_tracking::board::board_pose(&geometry, black_box(&dets), &calib, None)
            .unwrap_or_else(|e| panic!("no board pose from {} markers: {e}", dets.len()))
    };
    let _ = pose();
    g.bench_function("board_pose_real_24", |b| {
        b.iter(|| black_box(pose()));
    });
    g.finish();
}

criterion_group!(benches, bench, default_scene, board_scene);
criterion_main!(benches);
