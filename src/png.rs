//! PNG encoding of a Bevy `Image` (the screenshots), through the runner's PNG writer, which the
//! plots share (the same bytes for the same pixels).

use bevy::image::Image;

/// Encodes an image as PNG bytes.
pub fn encode_image(image: Image) -> Result<Vec<u8>, crate::ImageError> {
    let rgba = image
        .try_into_dynamic()
        .map_err(|e| crate::ImageError::Encode(e.to_string()))?
        .to_rgba8();
    rpar_run::png::encode_rgba(&rgba)
}
