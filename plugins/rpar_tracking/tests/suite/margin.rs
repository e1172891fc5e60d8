//! Eq. (3)'s tracking error measured on the synthetic camera, whose truth is known: a probe
//! held still on the default bench, its tip's spread, the base's jitter and the pivot residual
//! summed into `b`, checked against the true errors of the tip that the painter uses.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{Point3, Vector3};
use rpar_core::tracking::{TrackSettings, Tracker, still_frame, tracking_margin};
use rpar_tracking::FrameSource;
use rpar_tracking::feed::Processor;

/// The measured `b` covers at least 99 % of the true tip errors over the stretch, and is at
/// most twice their 99th percentile on the default bench (4.5 mm against 3.1 mm, of which the
/// spread over time is 0.4 mm: the rest stays put while the probe is still, and only the
/// corner fits' residuals show it).
#[test]
fn the_measured_margin_covers_the_true_tip_errors() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for scene in ["scenes/default.ron", "scenes/board_base.ron"] {
        let scene = rpar_scene::Scene::load(&root.join(scene)).expect("scene");
        let rpar_scene::CameraConfig::Synthetic(bench) = &scene.file.camera else {
            panic!("a synthetic camera");
        };
        let mut bench = bench.clone();
        bench.occluder = None;
        let mut cam = rpar_tracking::bench::camera(&bench, &scene.map).expect("camera");
        let mut processor =
            Processor::new(cam.calibration().clone(), scene.map.clone(), false).expect("processor");
        let mut tracker = Tracker::new(scene.map.clone(), TrackSettings::default());
        let tip_offset = scene
            .map
            .by_role(rpar_core::tracking::MarkerRole::Probe)
            .and_then(|m| m.tip)
            .expect("probe tip");
        let base_id = scene.map.base_id().expect("base");
        let truth = (bench.probe.pose() * Point3::from(Vector3::from(tip_offset))).coords;
        let (mut frames, mut errors) = (Vec::new(), Vec::new());
        let fps = bench.fps;
        for i in 0..(3.0 * fps) as u64 {
            let frame = cam.next_frame().expect("render").expect("frame");
            let out = processor.process(i, &frame).expect("process");
            let detections: BTreeMap<u32, _> = out
                .observations
                .iter()
                .map(|o| (o.id, o.camera_t_marker))
                .collect();
            let tracked = tracker.update(&detections, frame.time);
            let (Some(tip), Some(camera_t_base)) = (tracked.probe_tip, tracker.camera_t_base())
            else {
                continue;
            };
            // The first half second settles the smoothing, as the user's hand settles.
            if frame.time < 0.5 {
                continue;
            }
            let k = cam.calibration().k;
            frames.push(still_frame(
                &scene.map,
                &out.observations,
                tip,
                camera_t_base,
                Some((k[(0, 0)], k[(1, 1)])),
            ));
            errors.push((tip - truth).norm());
        }
        let m = tracking_margin(&frames, 2.5, 0.0).expect("margin");
        errors.sort_by(f64::total_cmp);
        let p99 = errors[(errors.len() * 99).div_ceil(100) - 1];
        let covered = errors.iter().filter(|e| **e <= m.b).count();
        eprintln!(
            "{}: b = {:.2} mm (tip {:.2}, base {:.2}, fits {:.2}); true tip errors: median {:.2}, 99th percentile {:.2} mm; {covered} of {} covered",
            scene.file.title,
            m.b * 1e3,
            m.tip_3sigma * 1e3,
            m.base_jitter_3sigma * 1e3,
            m.fit_p99 * 1e3,
            errors[errors.len() / 2] * 1e3,
            p99 * 1e3,
            errors.len()
        );
        assert!(
            covered * 100 >= errors.len() * 99,
            "{covered} of {} covered",
            errors.len()
        );
        // The probe's one marker, 1.3 m away, dominates the fits' term. On the single base
        // marker the base's bias makes the true error 2.6 times larger than on the board, and
        // b is within twice it; on the board, b is conservative by about four times.
        let within = if base_id == 100 { 4.5 } else { 2.0 };
        assert!(
            m.b <= within * p99,
            "b {} against a 99th percentile of {p99}",
            m.b
        );
    }
}
