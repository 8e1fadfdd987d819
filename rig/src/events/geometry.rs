use std::fmt;
use std::str::FromStr;

/// Sensor size in pixels. Prophesee formats address at most 2048 × 2048 (11-bit coordinates).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Geometry {
    pub width: u16,
    pub height: u16,
}

impl Geometry {
    pub const fn new(width: u16, height: u16) -> Self {
        Self { width, height }
    }

    /// Whether pixel (x, y) lies on the sensor.
    #[inline]
    pub fn contains(&self, x: u16, y: u16) -> bool {
        x < self.width && y < self.height
    }

    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }
}

impl fmt::Display for Geometry {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}", self.width, self.height)
    }
}

/// Why a `WxH` text is not a geometry.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("invalid geometry {text:?}: {reason} (expected WIDTHxHEIGHT, e.g. 1280x720)")]
pub struct GeometryError {
    pub text: String,
    pub reason: &'static str,
}

impl FromStr for Geometry {
    type Err = GeometryError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let err = |reason| GeometryError {
            text: text.to_string(),
            reason,
        };
        let (w, h) = text
            .trim()
            .split_once(['x', 'X'])
            .ok_or_else(|| err("missing 'x'"))?;
        let width: u16 = w.trim().parse().map_err(|_| err("width is not a number"))?;
        let height: u16 = h
            .trim()
            .parse()
            .map_err(|_| err("height is not a number"))?;
        if width == 0 || height == 0 {
            return Err(err("width and height must be positive"));
        }
        if width > 2048 || height > 2048 {
            return Err(err(
                "Prophesee formats address at most 2048 pixels per axis",
            ));
        }
        Ok(Self { width, height })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_prints() {
        let g: Geometry = "1280x720".parse().unwrap();
        assert_eq!(g, Geometry::new(1280, 720));
        assert_eq!(g.to_string(), "1280x720");
        assert!(g.contains(1279, 719));
        assert!(!g.contains(1280, 0));
        assert!("1280".parse::<Geometry>().is_err());
        assert!("0x5".parse::<Geometry>().is_err());
        assert!("axb".parse::<Geometry>().is_err());
        assert!("4096x10".parse::<Geometry>().is_err());
    }
}
