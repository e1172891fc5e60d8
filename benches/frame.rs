//! The per-frame work of the AR view, excluding rendering, at 640×480 with the synthetic
//! camera: detection and poses of the frame (the camera worker's share), and one app update of
//! tracking, probe, IK and link transforms (the main thread's share); and the same update while
//! painting into a CFV of about 10k spheres (10k sphere entities, the paint sample's coverage
//! test and the live check of the robot against the volume).

use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use bevy::time::TimeUpdateStrategy;
use criterion::{Criterion, criterion_group, criterion_main};
use rpar_camera::MarkerObservations;
use rpar_scene::CameraConfig;
use rpar_scene::Scene;
use rpar_tracking::FrameSource;
use rpar_tracking::feed::Processor;

fn frame_work(c: &mut Criterion) {
    let scene = Scene::load(Path::new("scenes/default.ron")).expect("default scene");
    let CameraConfig::Synthetic(bench) = &scene.file.camera else {
        panic!("the default scene has the synthetic camera");
    };
    let mut camera = rpar_tracking::bench::camera(bench, &scene.map).expect("camera");
    let frame = camera.next_frame().expect("render").expect("frame");
    let mut processor = Processor::new(
        rpar_tracking::bench::calibration(bench),
        scene.map.clone(),
        true,
    )
    .expect("proc");
    let processed = processor.process(0, &frame).expect("process");
    assert!(processed.observations.len() >= 2, "base and probe are seen");

    let mut g = c.benchmark_group("ar_frame_640x480");
    g.bench_function("detect_pose_convert", |b| {
        b.iter(|| black_box(processor.process(1, &frame).expect("process")));
    });

    let mut app = rpar::app::build(&scene, rpar::app::Mode::Headless);
    app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        1.0 / 30.0,
    )));
    // The headless build has no camera thread here: frames are injected as the worker sends them.
    app.world_mut()
        .remove_resource::<rpar_camera::CameraSource>();
    app.finish();
    app.cleanup();
    app.update();
    let obs = processed.observations.clone();
    let mut t = 0.0;
    let mut i = 0u64;
    // One camera frame's observations, as the worker sends them, and one update.
    let mut frame = |app: &mut bevy::app::App| {
        t += 1.0 / 30.0;
        i += 1;
        app.world_mut().write_message(MarkerObservations {
            time: t,
            frame: i,
            observations: obs.clone(),
        });
        app.update();
    };
    g.bench_function("track_probe_ik_fk_update", |b| {
        b.iter(|| frame(&mut app));
    });
    // A 10,648-sphere CFV (r0 = 5 cm on a 3 cm lattice around the robot) with painting on.
    let mut spheres = Vec::new();
    for i in 0..22 {
        for j in 0..22 {
            for k in 0..22 {
                spheres.push(rpar_core::cfv::Sphere {
                    center: nalgebra::Vector3::new(
                        0.05 + 0.03 * f64::from(i),
                        -0.3 + 0.03 * f64::from(j),
                        0.05 + 0.03 * f64::from(k),
                    ),
                    radius: 0.05,
                    stroke: 0,
                });
            }
        }
    }
    app.insert_resource(rpar_cfv::CfvVolume(rpar_core::cfv::Cfv::from_spheres(
        spheres,
    )));
    app.world_mut()
        .write_message(rpar_markers::LatchProbeAction::<rpar_markers::Paint>::new(
            true,
        ));
    app.update();
    g.bench_function("paint_10k_spheres_update", |b| {
        b.iter(|| frame(&mut app));
    });
    let entities = {
        let w = app.world_mut();
        w.query::<&rpar_cfv::CfvSphere>().iter(w).count()
    };
    assert!(entities >= 10_648, "{entities} sphere entities");
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(Duration::from_secs(4)).warm_up_time(Duration::from_secs(1));
    targets = frame_work
}
criterion_main!(benches);
