//! The event frame `sink.rerun` logs per window: one class per pixel (no event, last event ON,
//! last event OFF), held as two bits per pixel and encoded as an indexed PNG of that depth.
//!
//! Why PNG and not Rerun's `SegmentationImage` of a byte per pixel: a raw frame of a
//! 1280 x 720 sensor is 0.9 MB, which Rerun copies and LZ4-compresses on its own threads.
//! Events fill 2-5 % of a window's pixels, so two bits per pixel and a fast deflate make the
//! frame a few tens of kB. Measured on a simulated quadrotor (docs/decisions.md): the frames'
//! share of the run's CPU fell from about 2.3 to 1 %. The viewer decodes PNG itself; what is
//! lost is the viewer naming a hovered pixel's class (the colours say it).

/// A pixel's class in an event frame.
pub const NO_EVENT: u8 = 0;
pub const ON_CLASS: u8 = 1;
pub const OFF_CLASS: u8 = 2;
/// RGB per class, in class order (the PNG's palette).
pub const PALETTE: [[u8; 3]; 3] = [[0, 0, 0], [64, 160, 255], [255, 80, 48]];

/// Why a frame could not be encoded (the encoder's own error).
#[derive(Debug, thiserror::Error)]
#[error("event frame: {0}")]
pub struct EncodeError(String);

/// A frame of classes, four pixels per byte, the first in the high bits: PNG's layout for
/// sub-byte depths, so that encoding is a copy into the compressor, and clearing a quarter
/// of a byte-per-pixel frame.
#[derive(Clone, Debug)]
pub struct EventFrame {
    width: u32,
    height: u32,
    row_bytes: usize,
    packed: Vec<u8>,
}

impl EventFrame {
    /// An empty frame ([`NO_EVENT`] everywhere); `None` for a zero width or height.
    pub fn new(width: u32, height: u32) -> Option<EventFrame> {
        if width == 0 || height == 0 {
            return None;
        }
        let row_bytes = (width as usize).div_ceil(4);
        Some(EventFrame { width, height, row_bytes, packed: vec![0; row_bytes * height as usize] })
    }

    /// Draws events: a pixel takes the class of its last event. Events outside the frame are
    /// left out.
    pub fn draw(&mut self, x: &[u16], y: &[u16], p: &[u8]) {
        let (width, height) = (self.width as usize, self.height as usize);
        for ((&x, &y), &p) in x.iter().zip(y).zip(p) {
            let (x, y) = (usize::from(x), usize::from(y));
            if x >= width || y >= height {
                continue;
            }
            let shift = 6 - 2 * (x % 4);
            let class = if p != 0 { ON_CLASS } else { OFF_CLASS };
            if let Some(byte) = self.packed.get_mut(y * self.row_bytes + x / 4) {
                *byte = (*byte & !(3 << shift)) | class << shift;
            }
        }
    }

    /// The class of a pixel ([`NO_EVENT`] outside the frame).
    pub fn class_at(&self, x: u32, y: u32) -> u8 {
        if x >= self.width || y >= self.height {
            return NO_EVENT;
        }
        let byte = self.packed[y as usize * self.row_bytes + x as usize / 4];
        (byte >> (6 - 2 * (x % 4))) & 3
    }

    /// The frame as an indexed PNG of 2 bits per pixel, leaving the frame empty for the next
    /// window.
    pub fn encode_png_and_clear(&mut self) -> Result<Vec<u8>, EncodeError> {
        let mut png = Vec::with_capacity(self.packed.len() / 8);
        let mut encoder = png::Encoder::new(&mut png, self.width, self.height);
        encoder.set_color(png::ColorType::Indexed);
        encoder.set_depth(png::BitDepth::Two);
        encoder.set_palette(PALETTE.concat());
        encoder.set_compression(png::Compression::Fast);
        // Filters predict continuous tones; a palette's indices have none to predict.
        encoder.set_filter(png::Filter::NoFilter);
        let mut writer = encoder.write_header().map_err(|e| EncodeError(e.to_string()))?;
        writer.write_image_data(&self.packed).map_err(|e| EncodeError(e.to_string()))?;
        writer.finish().map_err(|e| EncodeError(e.to_string()))?;
        self.packed.fill(0);
        Ok(png)
    }
}
