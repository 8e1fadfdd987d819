//! What the page can change — the method and t_ref — and the checks on every request
//! parameter (a bad value is an HTTP 400 with this module's message).
use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;

use serde::Serialize;

use crate::correct::Method;
use crate::timing::RowTiming;

/// A request parameter the page (or `--method`, `--t-ref`) got wrong; each names the parameter
/// and the value, and says what is allowed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("method `{value}` is unknown: expected auto, {known}")]
    UnknownMethod { value: String, known: String },
    #[error("t_ref `{value}` is not a row number or first/middle/last")]
    NotARow { value: String },
    #[error(
        "t_ref {value} is outside the frame: a whole row from 0 (first row) to {last} (last row)"
    )]
    OutsideFrame { value: f64, last: u32 },
    #[error("parameter `{name}` is unknown: the settings are method and t_ref")]
    UnknownSetting { name: String },
    #[error("panel `{value}` is unknown: rs.jpg, corrected.jpg or events.jpg")]
    UnknownPanel { value: String },
}

/// The method the page asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MethodChoice {
    /// The most accurate method that keeps up (see [`super::auto`]).
    Auto,
    Fixed(Method),
}

impl fmt::Display for MethodChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Auto => f.write_str("auto"),
            Self::Fixed(m) => f.write_str(m.name()),
        }
    }
}

impl FromStr for MethodChoice {
    type Err = ParamError;
    fn from_str(s: &str) -> Result<Self, ParamError> {
        if s.trim().eq_ignore_ascii_case("auto") {
            return Ok(Self::Auto);
        }
        s.parse::<Method>()
            .map(Self::Fixed)
            .map_err(|_| ParamError::UnknownMethod {
                value: s.to_string(),
                known: Method::ALL.map(|m| m.name()).join(", "),
            })
    }
}

/// t_ref as a row of the frame: its mid-exposure time is the GS time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TRef {
    First,
    /// Row (H−1)/2, as `evshutter correct --t-ref middle`.
    Middle,
    Last,
    Row(u32),
}

impl TRef {
    /// The row this t_ref names in a frame of `height` rows (`Err`: outside the frame).
    pub fn row(self, height: u32) -> Result<u32, ParamError> {
        let last = height.saturating_sub(1);
        match self {
            Self::First => Ok(0),
            Self::Middle => Ok(last / 2),
            Self::Last => Ok(last),
            Self::Row(r) if r <= last => Ok(r),
            Self::Row(r) => Err(ParamError::OutsideFrame {
                value: r as f64,
                last,
            }),
        }
    }

    /// The GS time of this t_ref for a frame with `timing` (clamped to the last row when a
    /// later frame is smaller than the one the row was chosen on).
    pub fn time_us(self, timing: &RowTiming) -> i64 {
        let row = self
            .row(timing.height)
            .unwrap_or(timing.height.saturating_sub(1));
        timing.row_mid_us(row)
    }

    /// Parses `first`, `middle`, `last` or a row number, checked against `height` rows.
    pub fn parse(s: &str, height: u32) -> Result<Self, ParamError> {
        let t = match s.trim() {
            "first" => Self::First,
            "middle" => Self::Middle,
            "last" => Self::Last,
            other => {
                let v: f64 = other.parse().map_err(|_| ParamError::NotARow {
                    value: s.to_string(),
                })?;
                let last = height.saturating_sub(1);
                if !v.is_finite() || v < 0.0 || v > last as f64 || v.fract() != 0.0 {
                    return Err(ParamError::OutsideFrame { value: v, last });
                }
                Self::Row(v as u32)
            }
        };
        t.row(height)?;
        Ok(t)
    }
}

impl fmt::Display for TRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::First => f.write_str("first"),
            Self::Middle => f.write_str("middle"),
            Self::Last => f.write_str("last"),
            Self::Row(r) => write!(f, "{r}"),
        }
    }
}

/// The page's settings; a change applies from the next frame on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Settings {
    pub method: MethodChoice,
    pub t_ref: TRef,
}

#[derive(Serialize)]
pub struct SettingsJson {
    pub method: String,
    pub t_ref: String,
    pub t_ref_row: u32,
    pub height: u32,
}

impl Settings {
    pub fn to_json(&self, height: u32) -> SettingsJson {
        SettingsJson {
            method: self.method.to_string(),
            t_ref: self.t_ref.to_string(),
            t_ref_row: self.t_ref.row(height).unwrap_or(0),
            height,
        }
    }

    /// These settings with a request's `method` and `t_ref` applied; any other parameter, an
    /// unknown method or a t_ref outside a frame of `height` rows is an error.
    pub fn with_query(
        &self,
        query: &BTreeMap<String, String>,
        height: u32,
    ) -> Result<Self, ParamError> {
        let mut out = *self;
        for (key, value) in query {
            match key.as_str() {
                "method" => out.method = value.parse()?,
                "t_ref" => out.t_ref = TRef::parse(value, height)?,
                other => {
                    return Err(ParamError::UnknownSetting {
                        name: other.to_string(),
                    })
                }
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q(pairs: &[(&str, &str)]) -> BTreeMap<String, String> {
        pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    }

    #[test]
    fn queries_are_checked() {
        let s = Settings {
            method: MethodChoice::Auto,
            t_ref: TRef::Middle,
        };
        let ok = s
            .with_query(&q(&[("method", "warp"), ("t_ref", "99")]), 100)
            .unwrap();
        assert_eq!(ok.method, MethodChoice::Fixed(Method::Warp));
        assert_eq!(ok.t_ref, TRef::Row(99));
        let e = s
            .with_query(&q(&[("method", "sharpen")]), 100)
            .unwrap_err()
            .to_string();
        assert!(e.contains("sharpen") && e.contains("integrate"), "{e}");
        let e = s
            .with_query(&q(&[("t_ref", "100")]), 100)
            .unwrap_err()
            .to_string();
        assert!(e.contains("outside the frame") && e.contains("99"), "{e}");
        for bad in ["-1", "1.5", "NaN", "soon"] {
            assert!(s.with_query(&q(&[("t_ref", bad)]), 100).is_err(), "{bad}");
        }
        assert!(s.with_query(&q(&[("speed", "2")]), 100).is_err());
    }

    #[test]
    fn a_bad_parameter_names_the_parameter_and_value() {
        let s = Settings {
            method: MethodChoice::Auto,
            t_ref: TRef::Middle,
        };
        let e = s.with_query(&q(&[("t_ref", "soon")]), 100).unwrap_err();
        assert_eq!(
            e,
            ParamError::NotARow {
                value: "soon".into()
            }
        );
        assert_eq!(
            e.to_string(),
            "t_ref `soon` is not a row number or first/middle/last"
        );
        let e = s.with_query(&q(&[("speed", "2")]), 100).unwrap_err();
        assert_eq!(
            e.to_string(),
            "parameter `speed` is unknown: the settings are method and t_ref"
        );
        let e = s.with_query(&q(&[("t_ref", "1.5")]), 100).unwrap_err();
        assert_eq!(
            e.to_string(),
            "t_ref 1.5 is outside the frame: a whole row from 0 (first row) to 99 (last row)"
        );
    }

    #[test]
    fn middle_is_the_offline_middle() {
        let t = RowTiming::new(625, 1000, 20_000, 0).unwrap();
        assert_eq!(TRef::Middle.time_us(&t), t.middle_mid_us());
        assert_eq!(TRef::Row(624).time_us(&t), t.last_row_mid_us());
    }
}
