//! The command line's exit codes: each kind of failure maps to its code (2 bad input, 3 no
//! solution, 1 rpar itself), and located errors print their file and line.

use rpar::error::{CliError, EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_NO_SOLUTION};
use rpar_core::IkError;
use rpar_core::io::CsvError;
use rpar_scene::SceneError;
use rpar_tracking::TrackingError;

#[test]
fn each_failure_maps_to_its_exit_code() {
    let unreachable = CliError::from(IkError::OutOfReach {
        reason: "wrist centre beyond the arm",
        shortfall: 0.2,
    });
    let past_limits = CliError::from(IkError::JointLimits {
        candidates: 8,
        worst_joint: 5,
        worst_excess_deg: 50.0,
    });
    let not_finite = CliError::from(IkError::NotFinite);
    let scene = CliError::from(SceneError::Version {
        path: "s.ron".into(),
        found: 7,
    });
    let csv = CliError::from(CsvError {
        path: "d.csv".into(),
        line: 3,
        message: "column x: expected a number".into(),
    });
    let opencv = CliError::from(TrackingError::OpenCv(opencv_error()));
    let file = CliError::from(TrackingError::File {
        path: "cam.yaml".into(),
        message: "missing camera_matrix".into(),
    });
    let json =
        CliError::from(serde_json::from_str::<serde_json::Value>("{").expect_err("malformed"));
    let cases = [
        (&unreachable, EXIT_NO_SOLUTION),
        (&past_limits, EXIT_NO_SOLUTION),
        (&CliError::no_solution("leg 1: no path"), EXIT_NO_SOLUTION),
        (&not_finite, EXIT_BAD_INPUT),
        (&scene, EXIT_BAD_INPUT),
        (&csv, EXIT_BAD_INPUT),
        (&file, EXIT_BAD_INPUT),
        (
            &CliError::bad_input("--q: expected 6 numbers"),
            EXIT_BAD_INPUT,
        ),
        (&opencv, EXIT_INTERNAL),
        (&json, EXIT_INTERNAL),
        (
            &CliError::Internal("3 demo checks failed".into()),
            EXIT_INTERNAL,
        ),
    ];
    for (e, code) in cases {
        assert_eq!(e.code(), code, "{e}");
    }
    assert_eq!(
        scene.to_string(),
        "s.ron: version 7: this rpar reads version 1"
    );
    assert_eq!(csv.to_string(), "d.csv:3: column x: expected a number");
}

fn opencv_error() -> opencv::Error {
    opencv::Error::new(opencv::core::StsError, "detector failed")
}
