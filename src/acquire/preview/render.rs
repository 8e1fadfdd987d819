//! The three panels as 8-bit RGB: the RS frame as it came, a corrected image (linear light →
//! the frame's transfer through a table), and the event image (ON red, OFF blue on grey, in
//! frame coordinates through the alignment; the overlay convention of
//! `calibrate::overlay`). A GS frame's second panel is the frame with its events overlaid.
use std::sync::OnceLock;

use evshutter_rig::device::{Image, PixelFormat};
use evshutter_rig::events::EventSlice;

use crate::correct::alignment::EventToFrame;
use crate::image::{FloatImage, ImageSizeError, Transfer};

/// An 8-bit RGB image.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rgb8 {
    pub width: usize,
    pub height: usize,
    pub data: Vec<u8>,
}

/// Panels at least this wide are shown at half size where that is all the page shows (three
/// side by side on a screen): the RS and event panels.
pub const HALF_FROM_WIDTH: usize = 640;

/// `img` at half size (2×2 means), when it is at least [`HALF_FROM_WIDTH`] wide; JPEG then
/// encodes a quarter of the pixels.
pub fn for_view(img: Rgb8) -> Rgb8 {
    if img.width < HALF_FROM_WIDTH || img.height < 2 {
        return img;
    }
    let (w, h) = (img.width / 2, img.height / 2);
    let mut data = vec![0u8; w * h * 3];
    let row = img.width * 3;
    for (y, out) in data.chunks_exact_mut(w * 3).enumerate() {
        let (a, b) = (&img.data[2 * y * row..], &img.data[(2 * y + 1) * row..]);
        for x in 0..w {
            for c in 0..3 {
                let i = 6 * x + c;
                let sum = a[i] as u16 + a[i + 3] as u16 + b[i] as u16 + b[i + 3] as u16;
                out[3 * x + c] = ((sum + 2) / 4) as u8;
            }
        }
    }
    Rgb8 {
        width: w,
        height: h,
        data,
    }
}

const LUT_SIZE: usize = 1 << 16;

fn lut(transfer: Transfer) -> &'static [u8] {
    static SRGB: OnceLock<Vec<u8>> = OnceLock::new();
    static LINEAR: OnceLock<Vec<u8>> = OnceLock::new();
    let cell = match transfer {
        Transfer::Linear => &LINEAR,
        _ => &SRGB,
    };
    cell.get_or_init(|| {
        (0..LUT_SIZE)
            .map(|i| {
                let v = transfer.from_linear(i as f32 / (LUT_SIZE - 1) as f32);
                (v.clamp(0.0, 1.0) * 255.0).round() as u8
            })
            .collect()
    })
}

/// A linear-light image encoded with `transfer` to 8 bits (grey replicated to RGB).
pub fn encode_linear(img: &FloatImage, transfer: Transfer) -> Rgb8 {
    let (w, h, c) = img.dims();
    let t: &[u8; LUT_SIZE] = lut(transfer)
        .try_into()
        .expect("the table has LUT_SIZE entries");
    // Branch-free (a compare and a select): NaN fails `v > 0` and goes to 0, the `min` keeps
    // the index within the table, and the conversion goes through u32 (f32 → usize is a branchy
    // sequence on x86-64, which has no unsigned conversion). This was 8.5 ns a value with a
    // branch per case and a bounds check, about 7 % of a live replay's CPU at 970×625.
    let code = |v: f32| -> u8 {
        let v = if v > 0.0 { v.min(1.0) } else { 0.0 };
        t[(v * (LUT_SIZE - 1) as f32 + 0.5) as u32 as u16 as usize]
    };
    let data = match c {
        3 => img.data().iter().map(|&v| code(v)).collect(),
        _ => {
            let mut data = Vec::with_capacity(w * h * 3);
            for px in img.data().chunks_exact(c.max(1)) {
                let v = code(px[0]);
                data.extend_from_slice(&[v, v, v]);
            }
            data
        }
    };
    Rgb8 {
        width: w,
        height: h,
        data,
    }
}

/// A camera frame's codes as 8-bit RGB, without a round trip through linear light (16-bit
/// codes are rounded to 8; float frames are encoded with `transfer`).
pub fn frame_codes(image: &Image, transfer: Transfer) -> Result<Rgb8, ImageSizeError> {
    let layout = image.layout();
    let (w, h) = (layout.width as usize, layout.height as usize);
    let view = image.view();
    let to8 = |v: u16| ((v as u32 * 255 + 32767) / 65535) as u8;
    let mut data = Vec::with_capacity(w * h * 3);
    match layout.format {
        PixelFormat::Rgb8 => data.extend_from_slice(view.bytes()),
        PixelFormat::Mono8 => view.bytes().iter().for_each(|&v| data.extend([v, v, v])),
        PixelFormat::Rgb16 => data.extend(view.samples_u16().map(to8)),
        PixelFormat::Mono16 => view.samples_u16().for_each(|v| {
            let c = to8(v);
            data.extend([c, c, c])
        }),
        PixelFormat::Mono32f | PixelFormat::Rgb32f => {
            let img = crate::image::io::from_rig_image(image, transfer)?;
            return Ok(encode_linear(&img, transfer));
        }
    }
    Ok(Rgb8 {
        width: w,
        height: h,
        data,
    })
}

/// ON and OFF counts per frame pixel of `events` mapped through `alignment` into a `w`×`h`
/// frame (events-only sources: the identity on the event sensor).
fn counts(
    events: EventSlice<'_>,
    alignment: Option<&EventToFrame>,
    w: usize,
    h: usize,
) -> Vec<i32> {
    let mut acc = vec![0i32; w * h];
    match alignment.filter(|a| !a.is_identity()) {
        Some(a) => {
            for i in 0..events.len() {
                let Some((fx, fy)) = a.map(events.x[i], events.y[i]) else {
                    continue;
                };
                let (x, y) = (fx.round(), fy.round());
                if x < 0.0 || y < 0.0 || x >= w as f32 || y >= h as f32 {
                    continue;
                }
                acc[y as usize * w + x as usize] += if events.on[i] { 1 } else { -1 };
            }
        }
        // Event pixel = frame pixel (an identity alignment, or an events-only source): integer
        // positions, no mapping or rounding per event.
        None => {
            for ((&x, &y), &on) in events.x.iter().zip(events.y).zip(events.on) {
                let (x, y) = (x as usize, y as usize);
                if x < w && y < h {
                    acc[y * w + x] += if on { 1 } else { -1 };
                }
            }
        }
    }
    acc
}

/// The event image: grey where nothing happened, red where brightness rose (net ON events),
/// blue where it fell; saturating at `full` net events per pixel.
pub fn event_image(
    events: EventSlice<'_>,
    alignment: Option<&EventToFrame>,
    w: usize,
    h: usize,
) -> Rgb8 {
    let acc = counts(events, alignment, w, h);
    // A net count saturates at ±FULL, so a pixel has one of 2·FULL + 1 colours: mixed once.
    const FULL: i32 = 3;
    let colours: [[u8; 3]; (2 * FULL + 1) as usize] = std::array::from_fn(|k| {
        let n = k as i32 - FULL;
        let a = n.unsigned_abs() as f32 / FULL as f32;
        let mix = |to: f32| (128.0 + (to - 128.0) * a).round() as u8;
        if n > 0 {
            [mix(255.0), mix(20.0), mix(20.0)]
        } else if n < 0 {
            [mix(20.0), mix(60.0), mix(255.0)]
        } else {
            [128, 128, 128]
        }
    });
    let mut data = Vec::with_capacity(w * h * 3);
    for &n in &acc {
        data.extend(colours[(n.clamp(-FULL, FULL) + FULL) as usize]);
    }
    Rgb8 {
        width: w,
        height: h,
        data,
    }
}

/// A GS frame dimmed, with its events drawn through the calibration (ON red, OFF blue): when
/// the alignment and the clock are right, event edges sit on the frame's edges.
pub fn overlay(frame: &Rgb8, events: EventSlice<'_>, alignment: Option<&EventToFrame>) -> Rgb8 {
    let (w, h) = (frame.width, frame.height);
    let acc = counts(events, alignment, w, h);
    let mut data: Vec<u8> = frame
        .data
        .iter()
        .map(|&v| (v as u16 * 6 / 10) as u8)
        .collect();
    for (i, &n) in acc.iter().enumerate() {
        let px = &mut data[i * 3..i * 3 + 3];
        if n > 0 {
            px.copy_from_slice(&[255, 13, 13]);
        } else if n < 0 {
            px.copy_from_slice(&[13, 51, 255]);
        }
    }
    Rgb8 {
        width: w,
        height: h,
        data,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use evshutter_rig::events::EventBuffer;
    use evshutter_rig::Geometry;

    #[test]
    fn wide_panels_are_halved_by_2x2_means() {
        let (w, h) = (HALF_FROM_WIDTH + 2, 3);
        let data = (0..w * h * 3).map(|i| (i % 251) as u8).collect();
        let img = Rgb8 {
            width: w,
            height: h,
            data,
        };
        let half = for_view(img.clone());
        assert_eq!((half.width, half.height), (w / 2, 1));
        let at = |x: usize, y: usize, c: usize| img.data[(y * w + x) * 3 + c] as u16;
        for x in [0, 5, w / 2 - 1] {
            let sum = at(2 * x, 0, 1) + at(2 * x + 1, 0, 1) + at(2 * x, 1, 1) + at(2 * x + 1, 1, 1);
            assert_eq!(half.data[3 * x + 1] as u16, (sum + 2) / 4);
        }
        let small = Rgb8 {
            width: 100,
            height: 10,
            data: vec![7; 3000],
        };
        assert_eq!(for_view(small.clone()), small);
    }

    #[test]
    fn lut_matches_the_transfer() {
        let img = FloatImage::from_fn(256, 1, 1, |x, _, p| p[0] = x as f32 / 255.0).unwrap();
        let out = encode_linear(&img, Transfer::Srgb);
        for x in 0..256 {
            let want = (Transfer::Srgb.from_linear(x as f32 / 255.0) * 255.0).round() as i32;
            assert!((out.data[x * 3] as i32 - want).abs() <= 1, "{x}");
        }
        let odd = FloatImage::from_vec(4, 1, 1, vec![f32::NAN, -1.0, 2.0, f32::INFINITY]).unwrap();
        assert_eq!(
            encode_linear(&odd, Transfer::Srgb).data,
            [0, 0, 0, 0, 0, 0, 255, 255, 255, 255, 255, 255]
        );
    }

    #[test]
    fn events_are_coloured_where_they_map() {
        let mut ev = EventBuffer::new();
        for _ in 0..3 {
            ev.push(1, 0, 0, true);
            ev.push(3, 1, 0, false);
        }
        let a = EventToFrame::identity(Geometry::new(4, 2), 4, 2).unwrap();
        let img = event_image(ev.as_slice(), Some(&a), 4, 2);
        assert_eq!(&img.data[3..6], &[255, 20, 20]);
        assert_eq!(&img.data[(4 + 3) * 3..(4 + 3) * 3 + 3], &[20, 60, 255]);
        assert_eq!(&img.data[0..3], &[128, 128, 128]);
    }

    #[test]
    fn the_identity_shortcut_draws_what_the_mapping_draws() {
        use evshutter_calibration::Homography;
        let g = Geometry::new(6, 4);
        let mut ev = EventBuffer::new();
        for (x, y, on) in [
            (0, 0, true),
            (5, 3, false),
            (2, 1, true),
            (2, 1, true),
            (9, 9, true),
        ] {
            ev.push(x, y, 0, on);
        }
        let identity = EventToFrame::identity(g, 6, 4).unwrap();
        let one = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let mapped = EventToFrame::homography(g, 6, 4, Homography::from_row_major(one)).unwrap();
        assert!(identity.is_identity() && !mapped.is_identity());
        let a = counts(ev.as_slice(), Some(&identity), 6, 4);
        assert_eq!(a, counts(ev.as_slice(), Some(&mapped), 6, 4));
        assert_eq!(a, counts(ev.as_slice(), None, 6, 4));
        // (9, 9) is off the frame; (2, 1) fired twice.
        assert_eq!(
            (
                a[0],
                a[6 + 2],
                a[3 * 6 + 5],
                a.iter().map(|n| n.abs()).sum::<i32>()
            ),
            (1, 2, -1, 4)
        );
    }
}
