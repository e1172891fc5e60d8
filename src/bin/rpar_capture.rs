//! `rpar-capture`: serves a camera's or a video file's frames to `rpar` over a pipe, so that
//! `rpar` itself need not load OpenCV's `videoio` (see `rpar_tracking::capture`).
//!
//! `rpar-capture camera DEVICE WIDTH HEIGHT FPS` or `rpar-capture video PATH`.

fn main() -> std::process::ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    rpar_tracking::capture::helper_main(&args)
}
