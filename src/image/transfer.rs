//! Transfer functions: how a stored or delivered pixel value relates to linear irradiance.
use std::fmt;
use std::str::FromStr;
use std::sync::OnceLock;

/// The photometric encoding of stored pixel values.
///
/// Event pixels respond to the log of *linear* irradiance, while frame cameras usually deliver
/// gamma-encoded (sRGB-like) values; mixing the two makes every event-based photometric step
/// wrong by a gamma. Every frame source therefore declares its transfer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Transfer {
    /// Values are proportional to irradiance (raw sensor data, EXR, our simulator's linear mode).
    Linear,
    /// IEC 61966-2-1 sRGB encoding (what PNG/JPEG photographs and most UVC cameras deliver).
    Srgb,
}

impl Transfer {
    pub const ALL: [Transfer; 2] = [Transfer::Linear, Transfer::Srgb];

    pub fn name(self) -> &'static str {
        match self {
            Transfer::Linear => "linear",
            Transfer::Srgb => "srgb",
        }
    }

    /// Encoded value (0..1) → linear value.
    #[inline]
    pub fn to_linear(self, v: f32) -> f32 {
        match self {
            Transfer::Linear => v,
            Transfer::Srgb => srgb_to_linear(v),
        }
    }

    /// Linear values of every 8-bit code (`to_linear(code / 255)`), computed once: decoding a
    /// frame by table instead of a `powf` per sample (a 970×625 RGB frame: 1.8 M of them, the
    /// largest cost of a live preview frame before this table).
    pub fn table_u8(self) -> &'static [f32; 256] {
        static TABLES: [OnceLock<Box<[f32; 256]>>; 2] = [OnceLock::new(), OnceLock::new()];
        TABLES[self as usize]
            .get_or_init(|| Box::new(std::array::from_fn(|c| self.to_linear(c as f32 / 255.0))))
    }

    /// Linear values of every 16-bit code (`to_linear(code / 65535)`), computed once (256 KiB).
    pub fn table_u16(self) -> &'static [f32] {
        static TABLES: [OnceLock<Vec<f32>>; 2] = [OnceLock::new(), OnceLock::new()];
        TABLES[self as usize].get_or_init(|| {
            (0..=u16::MAX)
                .map(|c| self.to_linear(c as f32 / 65535.0))
                .collect()
        })
    }

    /// Linear value → encoded value (0..1 for inputs in 0..1).
    #[inline]
    pub fn from_linear(self, v: f32) -> f32 {
        match self {
            Transfer::Linear => v,
            Transfer::Srgb => linear_to_srgb(v),
        }
    }
}

impl fmt::Display for Transfer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Transfer {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "linear" => Ok(Transfer::Linear),
            "srgb" => Ok(Transfer::Srgb),
            _ => Err(format!(
                "unknown transfer {s:?} (expected \"linear\" or \"srgb\")"
            )),
        }
    }
}

/// sRGB decoding (IEC 61966-2-1), extended as an odd function below 0.
#[inline]
pub fn srgb_to_linear(v: f32) -> f32 {
    let a = v.abs();
    let l = if a <= 0.04045 {
        a / 12.92
    } else {
        ((a + 0.055) / 1.055).powf(2.4)
    };
    l.copysign(v)
}

/// sRGB encoding (IEC 61966-2-1), extended as an odd function below 0.
#[inline]
pub fn linear_to_srgb(v: f32) -> f32 {
    let a = v.abs();
    let e = if a <= 0.003_130_8 {
        a * 12.92
    } else {
        1.055 * a.powf(1.0 / 2.4) - 0.055
    };
    e.copysign(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_round_trips_and_hits_known_points() {
        for i in 0..=1000 {
            let v = i as f32 / 1000.0;
            let back = linear_to_srgb(srgb_to_linear(v));
            assert!((back - v).abs() < 2e-6, "{v} -> {back}");
        }
        // Mid grey: sRGB 0.5 is 21.4 % linear.
        assert!((srgb_to_linear(0.5) - 0.214_041).abs() < 1e-5);
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn decoding_tables_equal_the_function_bit_for_bit() {
        for t in Transfer::ALL {
            for c in 0..=255u16 {
                let want = t.to_linear(c as f32 / 255.0);
                assert_eq!(
                    t.table_u8()[c as usize].to_bits(),
                    want.to_bits(),
                    "{t} {c}"
                );
            }
            for c in (0..=u16::MAX).step_by(97).chain([u16::MAX]) {
                let want = t.to_linear(c as f32 / 65535.0);
                assert_eq!(
                    t.table_u16()[c as usize].to_bits(),
                    want.to_bits(),
                    "{t} {c}"
                );
            }
        }
    }

    #[test]
    fn names_parse() {
        for t in Transfer::ALL {
            assert_eq!(t.name().parse::<Transfer>().unwrap(), t);
        }
        assert!("gamma".parse::<Transfer>().unwrap_err().contains("gamma"));
    }
}
