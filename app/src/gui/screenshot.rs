//! Writes a window screenshot as PNG and says how many distinct colours it has (a blank
//! window has one or two).

use std::collections::HashSet;
use std::io::BufWriter;
use std::path::Path;

/// Writes `image` to `path`; returns the number of distinct colours (capped at 10,000).
pub fn write_png(path: &Path, image: &egui::ColorImage) -> anyhow::Result<usize> {
    let [w, h] = image.size;
    let mut bytes = Vec::with_capacity(w * h * 4);
    let mut colours = HashSet::new();
    for c in &image.pixels {
        bytes.extend_from_slice(&c.to_array());
        if colours.len() < 10_000 {
            colours.insert(c.to_array());
        }
    }
    let file = std::fs::File::create(path)?;
    let mut encoder = png::Encoder::new(BufWriter::new(file), u32::try_from(w)?, u32::try_from(h)?);
    encoder.set_color(png::ColorType::Rgba);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(&bytes)?;
    writer.finish()?;
    Ok(colours.len())
}
