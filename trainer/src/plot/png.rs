//! PNG encoding of the figures' pixel buffers.

use crate::error::TrainerError;

/// Encodes `width` x `height` RGBA pixels as PNG bytes.
pub fn png_bytes(width: usize, height: usize, rgba: &[u8]) -> Result<Vec<u8>, TrainerError> {
    encode(width, height, rgba, png::ColorType::Rgba)
}

/// Encodes `width` x `height` RGB pixels (plotters' bitmap layout) as PNG bytes.
pub fn png_bytes_rgb(width: usize, height: usize, rgb: &[u8]) -> Result<Vec<u8>, TrainerError> {
    encode(width, height, rgb, png::ColorType::Rgb)
}

fn encode(
    width: usize,
    height: usize,
    pixels: &[u8],
    colour: png::ColorType,
) -> Result<Vec<u8>, TrainerError> {
    let err = |e: png::EncodingError| TrainerError::Draw {
        figure: format!("a {width} x {height} PNG"),
        detail: e.to_string(),
    };
    let (w, h) = (
        u32::try_from(width).map_err(|e| TrainerError::Draw {
            figure: "a PNG".into(),
            detail: format!("width {width}: {e}"),
        })?,
        u32::try_from(height).map_err(|e| TrainerError::Draw {
            figure: "a PNG".into(),
            detail: format!("height {height}: {e}"),
        })?,
    );
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(colour);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(err)?;
        writer.write_image_data(pixels).map_err(err)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pixels_survive_a_round_trip() {
        let rgba = [10u8, 20, 30, 255, 40, 50, 60, 128];
        let bytes = png_bytes(2, 1, &rgba).unwrap();
        let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
            .read_info()
            .unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (2, 1));
        assert_eq!(&buf[..8], &rgba);
        // A buffer of the wrong length is an error, not a panic.
        assert!(png_bytes_rgb(2, 2, &[0; 5]).is_err());
    }
}
