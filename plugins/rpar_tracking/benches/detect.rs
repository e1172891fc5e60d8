//! Criterion benchmarks of detection plus pose on synthetic frames at 640×480 and 1280×720
//! (two markers in view: the base and the probe).

use std::hint::black_box;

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
            },
            SyntheticMarker {
                id: 1,
                size: 0.05,
                keyframes: key(0.08, 0.45, 170.0),
            },
        ],
        charuco: None,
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

criterion_group!(benches, bench);
criterion_main!(benches);
