//! PNG encoding of RGBA pixels through the `image` crate, for screenshots (a Bevy `Image`) and
//! plots (RGB pixels).

use bevy::image::Image;

/// Encodes an image as PNG bytes.
pub fn encode_image(image: Image) -> Result<Vec<u8>, crate::ImageError> {
    let rgba = image
        .try_into_dynamic()
        .map_err(|e| crate::ImageError::Encode(e.to_string()))?
        .to_rgba8();
    write_png(&rgba)
}

/// Encodes 8-bit RGB pixels (row-major) as PNG bytes, as RGBA (opaque), the format
/// [`encode_image`] writes. Straight to the `image` crate's encoder: through a Bevy `Image`, the
/// conversions and copies were half of a plot's time in the test build.
pub fn encode_rgb(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>, crate::ImageError> {
    let mut rgba = vec![255u8; rgb.len() / 3 * 4];
    for (out, p) in rgba.chunks_exact_mut(4).zip(rgb.chunks_exact(3)) {
        out[..3].copy_from_slice(p);
    }
    let image = image::RgbaImage::from_raw(width, height, rgba).ok_or_else(|| {
        crate::ImageError::Encode(format!(
            "{} bytes of RGB are not a {width} × {height} image",
            rgb.len()
        ))
    })?;
    write_png(&image)
}

/// The PNG file of RGBA pixels.
fn write_png(rgba: &image::RgbaImage) -> Result<Vec<u8>, crate::ImageError> {
    let mut png = Vec::new();
    rgba.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| crate::ImageError::Encode(e.to_string()))?;
    Ok(png)
}
