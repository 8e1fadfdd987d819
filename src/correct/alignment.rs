//! Where an event pixel lands in the frame camera's image: the sensor alignment of a
//! beamsplitter rig.
//!
//! Event pixels are integers on the event sensor; after alignment they become *real-valued*
//! frame coordinates (pixel centres at integers), because the two sensors' pixel grids never
//! coincide. Everything downstream (FnF's row filter, accumulations, voxel grids) works in frame
//! coordinates, so the row an event belongs to is the frame row it lands on — that row's
//! mid-exposure time is what FnF compares the event's time with.
//!
//! Two mappings exist today: the identity (equal sizes, until calibration says otherwise) and a
//! 3×3 [`Homography`] (a planar scene or a distant one, which is what a beamsplitter calibration
//! estimates). Hot loops are generic over [`MapPoint`], so each mapping gets its own compiled
//! loop and the identity costs nothing.
use evshutter_calibration::Homography;
use evshutter_rig::Geometry;

/// An event-to-frame mapping that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AlignmentError {
    #[error("identity alignment needs equal sizes: event sensor {event}, frame {frame_width}x{frame_height} (give the event_to_frame homography)")]
    SizeMismatch {
        event: Geometry,
        frame_width: usize,
        frame_height: usize,
    },
    #[error("event_to_frame homography: {0}")]
    Homography(String),
}

/// Maps an event pixel to frame coordinates; `None` when it lands outside the frame.
pub trait MapPoint: Sync {
    fn map(&self, x: u16, y: u16) -> Option<(f32, f32)>;
}

/// Equal pixel grids.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Identity;

impl MapPoint for Identity {
    #[inline(always)]
    fn map(&self, x: u16, y: u16) -> Option<(f32, f32)> {
        Some((x as f32, y as f32))
    }
}

/// A homography from event pixel (x, y, 1) to frame (u, v, w), checked over the event sensor,
/// with the frame bounds it is clipped to.
#[derive(Clone, Debug, PartialEq)]
pub struct ClippedHomography {
    h: Homography,
    /// Frame coordinates outside `[-0.5, size-0.5)` (the pixel area) are outside the frame.
    frame_width: f64,
    frame_height: f64,
}

impl ClippedHomography {
    /// Checks the matrix as given (not rescaled): finite, invertible, and mapping the whole
    /// event sensor in front of the frame camera (w > 0 at every corner, so no event pixel maps
    /// through infinity).
    pub fn new(
        h: Homography,
        event: Geometry,
        frame_width: usize,
        frame_height: usize,
    ) -> Result<Self, AlignmentError> {
        let m = h.matrix();
        if let Some(v) = h.to_row_major().iter().find(|v| !v.is_finite()) {
            return Err(AlignmentError::Homography(format!(
                "entry {v} is not finite"
            )));
        }
        let det = m.determinant();
        let scale = m.iter().map(|v| v.abs()).fold(0.0, f64::max);
        if det.abs() <= 1e-12 * scale.powi(3) {
            return Err(AlignmentError::Homography(format!(
                "singular (determinant {det:e})"
            )));
        }
        let (x1, y1) = (event.width as f64 - 1.0, event.height as f64 - 1.0);
        for (x, y) in [(0.0, 0.0), (x1, 0.0), (0.0, y1), (x1, y1)] {
            let den = m[(2, 0)] * x + m[(2, 1)] * y + m[(2, 2)];
            if den <= 0.0 {
                return Err(AlignmentError::Homography(format!(
                    "event pixel ({x}, {y}) maps behind the camera (w = {den})"
                )));
            }
        }
        Ok(Self {
            h,
            frame_width: frame_width as f64,
            frame_height: frame_height as f64,
        })
    }

    /// The event → frame homography.
    pub fn homography(&self) -> &Homography {
        &self.h
    }

    /// Frame coordinates of a real event position, unclipped.
    #[inline]
    pub fn apply(&self, x: f64, y: f64) -> (f64, f64) {
        self.h.apply(x, y)
    }
}

impl MapPoint for ClippedHomography {
    #[inline]
    fn map(&self, x: u16, y: u16) -> Option<(f32, f32)> {
        let (u, v) = self.apply(x as f64, y as f64);
        // NaN fails both comparisons and is dropped too.
        let inside =
            u >= -0.5 && u < self.frame_width - 0.5 && v >= -0.5 && v < self.frame_height - 0.5;
        inside.then_some((u as f32, v as f32))
    }
}

/// The mapping a correction uses.
#[derive(Clone, Debug, PartialEq)]
pub enum Mapping {
    Identity,
    Homography(ClippedHomography),
}

/// The event sensor, the frame it maps into, and how.
#[derive(Clone, Debug, PartialEq)]
pub struct EventToFrame {
    event_geometry: Geometry,
    frame_width: usize,
    frame_height: usize,
    mapping: Mapping,
}

impl EventToFrame {
    /// The identity: event pixel (x, y) is frame pixel (x, y); sizes must agree.
    pub fn identity(
        event_geometry: Geometry,
        frame_width: usize,
        frame_height: usize,
    ) -> Result<Self, AlignmentError> {
        if event_geometry.width as usize != frame_width
            || event_geometry.height as usize != frame_height
        {
            return Err(AlignmentError::SizeMismatch {
                event: event_geometry,
                frame_width,
                frame_height,
            });
        }
        Ok(Self {
            event_geometry,
            frame_width,
            frame_height,
            mapping: Mapping::Identity,
        })
    }

    /// A homography from event pixels to frame pixels (`Homography::from_row_major` reads the
    /// 9 numbers that `event_to_frame` in the sequence manifest and calibration files store).
    pub fn homography(
        event_geometry: Geometry,
        frame_width: usize,
        frame_height: usize,
        h: Homography,
    ) -> Result<Self, AlignmentError> {
        let h = ClippedHomography::new(h, event_geometry, frame_width, frame_height)?;
        Ok(Self {
            event_geometry,
            frame_width,
            frame_height,
            mapping: Mapping::Homography(h),
        })
    }

    /// From a manifest's `[simulation] event_to_frame` (or a calibration table's key of the same
    /// name): 9 numbers, or absent for the identity.
    pub fn from_table(
        table: &toml::Table,
        event_geometry: Geometry,
        frame_width: usize,
        frame_height: usize,
    ) -> Result<Self, AlignmentError> {
        let Some(value) = table.get("event_to_frame") else {
            return Self::identity(event_geometry, frame_width, frame_height);
        };
        let bad = |why: String| AlignmentError::Homography(format!("event_to_frame: {why}"));
        let list = value
            .as_array()
            .ok_or_else(|| bad(format!("expected an array of 9 numbers, got {value}")))?;
        if list.len() != 9 {
            return Err(bad(format!("expected 9 numbers, got {}", list.len())));
        }
        let mut m = [0.0; 9];
        for (slot, v) in m.iter_mut().zip(list) {
            *slot = v
                .as_float()
                .or_else(|| v.as_integer().map(|i| i as f64))
                .ok_or_else(|| bad(format!("{v} is not a number")))?;
        }
        Self::homography(
            event_geometry,
            frame_width,
            frame_height,
            Homography::from_row_major(m),
        )
    }

    pub fn event_geometry(&self) -> Geometry {
        self.event_geometry
    }
    pub fn frame_size(&self) -> (usize, usize) {
        (self.frame_width, self.frame_height)
    }
    pub fn mapping(&self) -> &Mapping {
        &self.mapping
    }
    pub fn is_identity(&self) -> bool {
        matches!(self.mapping, Mapping::Identity)
    }

    /// Frame position of one event pixel (`None`: outside the frame).
    pub fn map(&self, x: u16, y: u16) -> Option<(f32, f32)> {
        match &self.mapping {
            Mapping::Identity => Identity.map(x, y),
            Mapping::Homography(h) => h.map(x, y),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_needs_equal_sizes() {
        let g = Geometry::new(8, 4);
        let a = EventToFrame::identity(g, 8, 4).unwrap();
        assert_eq!(a.map(7, 3), Some((7.0, 3.0)));
        let e = EventToFrame::identity(g, 9, 4).unwrap_err();
        assert!(e.to_string().contains("8x4"), "{e}");
        assert!(e.to_string().contains("9x4"), "{e}");
    }

    #[test]
    fn homography_maps_sub_pixel_and_clips() {
        let g = Geometry::new(10, 10);
        // Scale 0.5 and shift (1.25, -0.5): event (4, 3) → (3.25, 1.0).
        let m = [0.5, 0.0, 1.25, 0.0, 0.5, -0.5, 0.0, 0.0, 1.0];
        let a =
            EventToFrame::homography(g, g.width.into(), 5, Homography::from_row_major(m)).unwrap();
        assert_eq!(a.map(4, 3), Some((3.25, 1.0)));
        // Event row 0 maps to frame row -0.5: the top edge of the pixel area, still inside.
        assert_eq!(a.map(0, 0), Some((1.25, -0.5)));
        // Frame height 5: v = 0.5·9 − 0.5 = 4.0 inside; a smaller frame clips it.
        let small = EventToFrame::homography(g, 10, 4, Homography::from_row_major(m)).unwrap();
        assert_eq!(small.map(0, 9), None);
        // A perspective row: w = 1 + 0.01·x.
        let p = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.01, 0.0, 1.0];
        let a = EventToFrame::homography(g, 10, 10, Homography::from_row_major(p)).unwrap();
        let (u, v) = a.map(9, 9).unwrap();
        assert!((u - 9.0 / 1.09).abs() < 1e-5 && (v - 9.0 / 1.09).abs() < 1e-5);
    }

    #[test]
    fn bad_homographies_are_named() {
        let g = Geometry::new(10, 10);
        let singular = [1.0, 2.0, 0.0, 2.0, 4.0, 0.0, 0.0, 0.0, 1.0];
        let e =
            EventToFrame::homography(g, 10, 10, Homography::from_row_major(singular)).unwrap_err();
        assert!(e.to_string().contains("singular"), "{e}");
        let behind = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0, 1.0];
        let e =
            EventToFrame::homography(g, 10, 10, Homography::from_row_major(behind)).unwrap_err();
        assert!(e.to_string().contains("behind"), "{e}");
        let nan = [f64::NAN, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        assert!(EventToFrame::homography(g, 10, 10, Homography::from_row_major(nan)).is_err());
    }

    #[test]
    fn table_key_is_parsed_or_identity() {
        let g = Geometry::new(6, 4);
        let empty = toml::Table::new();
        assert!(EventToFrame::from_table(&empty, g, 6, 4)
            .unwrap()
            .is_identity());
        let t: toml::Table =
            toml::from_str("event_to_frame = [1, 0, 2.5, 0, 1, 0, 0, 0, 1]").unwrap();
        let a = EventToFrame::from_table(&t, g, 9, 4).unwrap();
        assert_eq!(a.map(1, 1), Some((3.5, 1.0)));
        let t: toml::Table = toml::from_str("event_to_frame = [1, 0, 2.5]").unwrap();
        let e = EventToFrame::from_table(&t, g, 9, 4).unwrap_err();
        assert!(e.to_string().contains("9 numbers"), "{e}");
        let t: toml::Table = toml::from_str("event_to_frame = \"x\"").unwrap();
        assert!(EventToFrame::from_table(&t, g, 9, 4).is_err());
    }
}
