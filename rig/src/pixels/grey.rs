//! `GREY` (V4L2) / `Mono8` (GenICam): one byte per pixel; only row padding is removed.
use super::{check_layout, rows, ConvertError, PackedLayout};

/// Copies the pixels of an 8-bit grey buffer into `out` as packed Mono8.
pub fn grey_to_mono8(
    src: &[u8],
    layout: PackedLayout,
    out: &mut Vec<u8>,
) -> Result<(), ConvertError> {
    let row = check_layout("GREY", src, layout, 1)?;
    out.clear();
    out.reserve(row * layout.height as usize);
    for r in rows(src, layout, row) {
        out.extend_from_slice(r);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn padding_is_dropped_and_pixels_kept() {
        // 3x2 with a stride of 5: the two padding bytes per row (0xEE) must not appear.
        let src = [1, 2, 3, 0xEE, 0xEE, 4, 5, 6];
        let mut out = vec![9; 20];
        grey_to_mono8(
            &src,
            PackedLayout {
                width: 3,
                height: 2,
                stride: 5,
            },
            &mut out,
        )
        .unwrap();
        assert_eq!(out, [1, 2, 3, 4, 5, 6]);
        assert!(grey_to_mono8(&src[..7], PackedLayout::packed(4, 2, 1), &mut out).is_err());
    }
}
