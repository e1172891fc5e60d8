//! Image files are read and written without OpenCV's imgcodecs (whose libraries cost every
//! start of `rpar`), and read as OpenCV reads them: PNG pixel for pixel, JPEG within the
//! decoders' rounding (a few grey levels at worst, a tenth on average); what `rpar` writes comes
//! back as it was.

use std::path::{Path, PathBuf};

use opencv::core::Mat;
use opencv::imgcodecs;
use opencv::prelude::*;
use rpar_tracking::source::{mat_from_pixels, read_image, read_image_grey, save_image};

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rpar-images-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("tmp");
    d.join(name)
}

fn opencv(path: &Path, flags: i32) -> Mat {
    let m = imgcodecs::imread(path.to_str().expect("utf-8"), flags).expect("imread");
    assert!(!m.empty(), "OpenCV reads {}", path.display());
    m
}

/// The largest difference of two 8-bit images of the same shape, and the mean one.
fn differences(a: &Mat, b: &Mat) -> (u8, f64) {
    assert_eq!(
        (a.rows(), a.cols(), a.channels()),
        (b.rows(), b.cols(), b.channels())
    );
    let (a, b) = (a.data_bytes().expect("a"), b.data_bytes().expect("b"));
    let worst = a
        .iter()
        .zip(b)
        .map(|(x, y)| x.abs_diff(*y))
        .max()
        .unwrap_or(0);
    let mean = a
        .iter()
        .zip(b)
        .map(|(x, y)| f64::from(x.abs_diff(*y)))
        .sum::<f64>()
        / a.len() as f64;
    (worst, mean)
}

/// PNGs (the marker prints, grey) come as OpenCV's `imread` gives them, pixel for pixel; the
/// real photographs (JPEG, colour and grey) as OpenCV's within the decoders' rounding.
#[test]
fn files_read_as_opencv_reads_them() {
    let png = data("../../assets/markers/charuco_7x5_40mm.png");
    let (worst, _) = differences(
        &read_image(&png).expect("png"),
        &opencv(&png, imgcodecs::IMREAD_UNCHANGED),
    );
    assert_eq!(worst, 0, "PNG pixel for pixel");
    for (jpeg, colour) in [
        ("../../tests/data/opencv/singlemarkersoriginal.jpg", true),
        ("../../tests/data/opencv/left/left01.jpg", false),
    ] {
        let path = data(jpeg);
        let ours = read_image(&path).expect("jpeg");
        assert_eq!(ours.channels(), if colour { 3 } else { 1 }, "{jpeg}");
        let flags = if colour {
            imgcodecs::IMREAD_COLOR
        } else {
            imgcodecs::IMREAD_GRAYSCALE
        };
        let (worst, mean) = differences(&ours, &opencv(&path, flags));
        eprintln!("{jpeg}: worst {worst}, mean {mean:.3} from OpenCV's");
        assert!(
            worst <= 6 && mean < 0.1,
            "{jpeg}: worst {worst}, mean {mean:.3}"
        );
        let (worst, mean) = differences(
            &read_image_grey(&path).expect("grey"),
            &opencv(&path, imgcodecs::IMREAD_GRAYSCALE),
        );
        // OpenCV takes a JPEG's grey straight from its luma; here it is converted from the
        // decoded colour, which rounds and clips on the way (9 levels at worst on the
        // photograph, 0.006 on average, measured).
        eprintln!("{jpeg} as grey: worst {worst}, mean {mean:.3} from OpenCV's");
        assert!(
            worst <= 10 && mean < 0.1,
            "{jpeg} as grey: worst {worst}, mean {mean:.3}"
        );
    }
}

/// What `save_image` writes reads back as it was (PNG and BMP exactly, JPEG at quality 95
/// closely), as OpenCV reads it too, through a temporary file; an unknown extension and a
/// missing folder are refused, naming the file, and leave nothing behind.
#[test]
fn written_images_read_back_and_bad_names_are_refused() {
    let (w, h) = (61u32, 37u32);
    let grey: Vec<u8> = (0..w * h).map(|i| (i * 7 % 251) as u8).collect();
    let bgr: Vec<u8> = (0..w * h * 3)
        .map(|i| ((i / 3) % 97 * (i % 3 + 1)) as u8)
        .collect();
    let images = [
        ("grey", mat_from_pixels(h, w, 1, &grey).expect("grey")),
        ("bgr", mat_from_pixels(h, w, 3, &bgr).expect("bgr")),
    ];
    for (name, image) in &images {
        for ext in ["png", "bmp", "jpg"] {
            let path = tmp(&format!("{name}.{ext}"));
            save_image(&path, image).expect("saved");
            let back = read_image(&path).expect("read back");
            let theirs = opencv(&path, imgcodecs::IMREAD_UNCHANGED);
            let (worst, mean) = differences(&back, image);
            if ext == "jpg" {
                // JPEG is lossy: these patterns are hard for it; a photograph's mean is lower.
                assert!(mean < 3.0, "{name}.{ext}: mean {mean:.2}");
            } else {
                assert_eq!(worst, 0, "{name}.{ext} exactly");
            }
            let (worst, _) = differences(&back, &theirs);
            eprintln!(
                "{name}.{ext}: worst {worst} from OpenCV's reading, mean {mean:.2} from the original"
            );
            assert!(
                worst <= 4,
                "{name}.{ext}: OpenCV reads it as we do ({worst})"
            );
            let leftovers = std::fs::read_dir(path.parent().expect("dir"))
                .expect("dir")
                .filter_map(Result::ok)
                .filter(|e| e.file_name().to_string_lossy().contains(".tmp."))
                .count();
            assert_eq!(leftovers, 0, "no temporary file is left");
        }
    }
    let e = save_image(&tmp("x.tiff"), &images[0].1)
        .expect_err("tiff")
        .to_string();
    assert!(
        e.contains("x.tiff") && e.contains(".png, .jpg or .bmp"),
        "{e}"
    );
    let missing = tmp("no/such/folder/x.png");
    let e = save_image(&missing, &images[0].1)
        .expect_err("no folder")
        .to_string();
    assert!(e.contains("x.png"), "{e}");
    let e = read_image(&tmp("nothing.png"))
        .expect_err("missing")
        .to_string();
    assert!(e.contains("nothing.png"), "{e}");
    let junk = tmp("junk.png");
    std::fs::write(&junk, b"not an image").expect("write");
    let e = read_image(&junk).expect_err("junk").to_string();
    assert!(e.contains("junk.png") && e.contains("cannot decode"), "{e}");
}
