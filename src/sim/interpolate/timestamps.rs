//! Frame timestamps files (`timestamps.txt`).
//!
//! Format: one time per line, in the order of the frames (sorted file names). Blank lines and
//! lines starting with `#` are ignored. The unit is chosen by [`TimeUnit`]; with
//! [`TimeUnit::Auto`] a file whose values are all integers is read as **microseconds** and a
//! file with any decimal point or exponent as **seconds** (what vid2e and most Python tools
//! write, e.g. `0.006250000`). A comment line `# unit: us` or `# unit: s` overrides Auto.
//! Seconds are converted exactly from the decimal digits (rounded to the nearest µs), not
//! through binary floating point. Times must increase strictly.
use std::path::Path;

/// How to read the numbers of a timestamps file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum TimeUnit {
    /// Integers are µs, decimals are seconds (see the module docs).
    #[default]
    Auto,
    Microseconds,
    Seconds,
}

impl std::str::FromStr for TimeUnit {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "auto" => Ok(Self::Auto),
            "us" | "µs" | "microseconds" => Ok(Self::Microseconds),
            "s" | "seconds" => Ok(Self::Seconds),
            _ => Err(format!("unknown time unit {s:?} (expected auto, us or s)")),
        }
    }
}

/// A timestamps file that cannot be used; every variant names the file (and line).
#[derive(Debug, thiserror::Error)]
pub enum TimestampsError {
    #[error("{path}: cannot read: {error}")]
    Read { path: String, error: String },
    #[error("{path}:{line}: {value:?} is not a time ({why})")]
    Parse {
        path: String,
        line: usize,
        value: String,
        why: &'static str,
    },
    #[error("{path}:{line}: {value:?} µs does not come after the previous time {previous} µs (times must increase)")]
    NotIncreasing {
        path: String,
        line: usize,
        value: i64,
        previous: i64,
    },
    #[error("{path}:{line}: unit {value:?} (expected us or s)")]
    Unit {
        path: String,
        line: usize,
        value: String,
    },
}

/// Parses a timestamps file into µs.
pub fn read_timestamps(path: &Path, unit: TimeUnit) -> Result<Vec<i64>, TimestampsError> {
    let text = std::fs::read_to_string(path).map_err(|e| TimestampsError::Read {
        path: path.display().to_string(),
        error: e.to_string(),
    })?;
    parse_timestamps(&text, unit, &path.display().to_string())
}

/// [`read_timestamps`] on text already in memory; `name` is used in errors.
pub fn parse_timestamps(
    text: &str,
    unit: TimeUnit,
    name: &str,
) -> Result<Vec<i64>, TimestampsError> {
    let mut unit = unit;
    let mut lines = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() {
            continue;
        }
        if let Some(comment) = line.strip_prefix('#') {
            if let Some(u) = comment.trim().strip_prefix("unit:") {
                let u = u.trim();
                unit = match u {
                    "us" | "µs" => TimeUnit::Microseconds,
                    "s" => TimeUnit::Seconds,
                    _ => {
                        return Err(TimestampsError::Unit {
                            path: name.into(),
                            line: i + 1,
                            value: u.into(),
                        })
                    }
                };
            }
            continue;
        }
        lines.push((i + 1, line));
    }
    if unit == TimeUnit::Auto {
        let decimal = lines.iter().any(|(_, l)| l.contains(['.', 'e', 'E']));
        unit = if decimal {
            TimeUnit::Seconds
        } else {
            TimeUnit::Microseconds
        };
    }
    let mut out: Vec<i64> = Vec::with_capacity(lines.len());
    for (line, value) in lines {
        let err = |why| TimestampsError::Parse {
            path: name.into(),
            line,
            value: value.into(),
            why,
        };
        let t = match unit {
            TimeUnit::Microseconds => value
                .parse::<i64>()
                .map_err(|_| err("expected an integer number of microseconds"))?,
            _ => seconds_to_us(value).map_err(err)?,
        };
        if let Some(&previous) = out.last() {
            if t <= previous {
                return Err(TimestampsError::NotIncreasing {
                    path: name.into(),
                    line,
                    value: t,
                    previous,
                });
            }
        }
        out.push(t);
    }
    Ok(out)
}

/// Decimal seconds → µs, rounded half away from zero. Plain decimals are converted digit by
/// digit (exact); exponent forms go through f64 (exact to well under 1 µs below 10⁸ s).
fn seconds_to_us(s: &str) -> Result<i64, &'static str> {
    const LIMIT: i64 = 1 << 60;
    if s.contains(['e', 'E']) {
        let v: f64 = s.parse().map_err(|_| "expected a number of seconds")?;
        let us = (v * 1e6).round();
        if !us.is_finite() || us.abs() > LIMIT as f64 {
            return Err("out of range");
        }
        return Ok(us as i64);
    }
    let (neg, body) = match s.strip_prefix('-') {
        Some(b) => (true, b),
        None => (false, s.strip_prefix('+').unwrap_or(s)),
    };
    let (int, frac) = body.split_once('.').unwrap_or((body, ""));
    if (int.is_empty() && frac.is_empty())
        || !int.bytes().all(|b| b.is_ascii_digit())
        || !frac.bytes().all(|b| b.is_ascii_digit())
    {
        return Err("expected a number of seconds");
    }
    let int_v: i64 = if int.is_empty() {
        0
    } else {
        int.parse().map_err(|_| "out of range")?
    };
    let mut us = int_v.checked_mul(1_000_000).ok_or("out of range")?;
    let digits = frac.as_bytes();
    let mut scale = 100_000;
    for &d in digits.iter().take(6) {
        us += (d - b'0') as i64 * scale;
        scale /= 10;
    }
    if digits.len() > 6 && digits[6] >= b'5' {
        us += 1;
    }
    if us > LIMIT {
        return Err("out of range");
    }
    Ok(if neg { -us } else { us })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_and_rounding() {
        assert_eq!(
            parse_timestamps("0\n6250\n\n# comment\n12500\n", TimeUnit::Auto, "t").unwrap(),
            vec![0, 6250, 12500]
        );
        assert_eq!(
            parse_timestamps(
                "0.000000000\n0.006250000\n0.0125\n1.0000005\n",
                TimeUnit::Auto,
                "t"
            )
            .unwrap(),
            vec![0, 6250, 12500, 1_000_001]
        );
        assert_eq!(
            parse_timestamps("# unit: s\n1\n2\n", TimeUnit::Auto, "t").unwrap(),
            vec![1_000_000, 2_000_000]
        );
        assert_eq!(
            parse_timestamps("1\n2\n", TimeUnit::Seconds, "t").unwrap(),
            vec![1_000_000, 2_000_000]
        );
        assert_eq!(
            parse_timestamps("1.5e-3\n-0.25\n", TimeUnit::Seconds, "t")
                .unwrap_err()
                .to_string(),
            "t:2: -250000 µs does not come after the previous time 1500 µs (times must increase)"
        );
        assert_eq!(seconds_to_us("-0.0000015"), Ok(-2));
        assert_eq!(seconds_to_us(".5"), Ok(500_000));
    }

    #[test]
    fn errors_name_file_line_and_value() {
        let e = parse_timestamps("0\n100\nabc\n", TimeUnit::Auto, "dir/timestamps.txt")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("dir/timestamps.txt:3") && e.contains("\"abc\""),
            "{e}"
        );
        let e = parse_timestamps("0\n1.5\n", TimeUnit::Microseconds, "x")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("x:2") && e.contains("1.5") && e.contains("integer"),
            "{e}"
        );
        let e = parse_timestamps("5\n5\n", TimeUnit::Auto, "x")
            .unwrap_err()
            .to_string();
        assert!(e.contains("x:2"), "{e}");
        let e = parse_timestamps("# unit: ms\n5\n", TimeUnit::Auto, "x")
            .unwrap_err()
            .to_string();
        assert!(e.contains("x:1") && e.contains("ms"), "{e}");
        assert!(
            read_timestamps(Path::new("/nonexistent/ts.txt"), TimeUnit::Auto)
                .unwrap_err()
                .to_string()
                .contains("/nonexistent/ts.txt")
        );
        assert!("ms".parse::<TimeUnit>().is_err());
    }
}
