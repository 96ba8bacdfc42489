//! Writing frames: 8-bit RGB PNG and 16-bit grey PNG depth (fixed units per step, 0 = no hit), atomically
//! (temporary file + rename, so a killed run never leaves half an image).

use std::path::Path;

use image::{ImageBuffer, Luma, Rgb};

use crate::types::Frame;

fn save_atomic<P, C>(img: &ImageBuffer<P, C>, path: &Path) -> std::io::Result<()>
where
    P: image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
    C: std::ops::Deref<Target = [P::Subpixel]>,
{
    let tmp = path.with_extension("png.tmp");
    img.save_with_format(&tmp, image::ImageFormat::Png)
        .map_err(std::io::Error::other)?;
    std::fs::rename(&tmp, path)
}

/// The frame's colour as an 8-bit PNG (values clamped to 0..1).
pub fn write_rgb_png(frame: &Frame, path: &Path) -> std::io::Result<()> {
    let img: ImageBuffer<Rgb<u8>, Vec<u8>> =
        ImageBuffer::from_raw(frame.width, frame.height, frame.rgb8())
            .ok_or_else(|| std::io::Error::other("frame size does not match its pixels"))?;
    save_atomic(&img, path)
}

/// Depth values (metres) as a 16-bit PNG in steps of `units_m` metres: `round(d / units_m)`, saturating at 65535;
/// 0 means nothing was hit.
pub fn depth_to_u16(depth: &[f32], units_m: f32) -> Vec<u16> {
    depth
        .iter()
        .map(|&d| {
            if d > 0.0 && d.is_finite() {
                (d / units_m).round().clamp(1.0, 65535.0) as u16
            } else {
                0
            }
        })
        .collect()
}

pub fn write_depth_png(
    depth: &[f32],
    width: u32,
    height: u32,
    units_m: f32,
    path: &Path,
) -> std::io::Result<()> {
    let img: ImageBuffer<Luma<u16>, Vec<u16>> =
        ImageBuffer::from_raw(width, height, depth_to_u16(depth, units_m))
            .ok_or_else(|| std::io::Error::other("depth size does not match the frame"))?;
    save_atomic(&img, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_quantises_and_saturates() {
        assert_eq!(
            depth_to_u16(&[0.0, 0.004, 1.234, 1e9, f32::NAN], 0.01),
            vec![0, 1, 123, 65535, 0]
        );
    }

    #[test]
    fn pngs_round_trip() {
        let dir = std::env::temp_dir().join(format!("splat_png_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = Frame {
            width: 2,
            height: 1,
            rgb: vec![glam::Vec3::new(1.0, 0.0, 0.5), glam::Vec3::ZERO],
            alpha: vec![1.0, 0.0],
            depth: vec![2.5, 0.0],
            depth_median: vec![2.5, 0.0],
        };
        write_rgb_png(&f, &dir.join("a.png")).unwrap();
        write_depth_png(&f.depth, 2, 1, 0.001, &dir.join("d.png")).unwrap();
        let rgb = image::open(dir.join("a.png")).unwrap().to_rgb8();
        assert_eq!(rgb.get_pixel(0, 0).0, [255, 0, 128]);
        let d = image::open(dir.join("d.png")).unwrap().to_luma16();
        assert_eq!(d.get_pixel(0, 0).0, [2500]);
        assert_eq!(d.get_pixel(1, 0).0, [0]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
