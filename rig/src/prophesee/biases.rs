//! IMX636 biases (reference notes §4): names, registers, and the offsets a user may apply.
//!
//! A bias is set as a signed *offset from the chip's factory value* (read from the low byte of
//! its register when the camera opens), as OpenEB exposes them: the same offset means the
//! same behaviour on two chips whose factory trims differ. As in OpenEB
//! (`I_LL_Biases::set`, `LL_Bias_Info::get_bias_range`), offsets are checked against the
//! *recommended* range unless the range check is bypassed, and then against the *allowed*
//! range; a refused offset names the range. The final byte is clamped to 0..=255.
use std::collections::BTreeMap;
use std::ops::RangeInclusive;

/// `buf_stg = 1` with `mux_en`, `buf_en`, `idac_en` and `single` set (OpenEB `BIAS_CONF`):
/// the upper bits of every bias write; the low byte is `idac_ctl`.
pub const BIAS_CONF: u32 = 0x11A1_0000;

/// One IMX636 bias.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BiasSpec {
    pub name: &'static str,
    pub register: u32,
    /// neuromorphic-drivers' default byte (a stand-in where no factory value was read).
    pub default: u8,
    /// OpenEB's allowed offset range; `None`: not user-adjustable.
    pub allowed: Option<RangeInclusive<i32>>,
    /// OpenEB's recommended offset range (values outside it are allowed but unusual).
    pub recommended: Option<RangeInclusive<i32>>,
}

const fn bias(
    name: &'static str,
    register: u32,
    default: u8,
    allowed: Option<RangeInclusive<i32>>,
    recommended: Option<RangeInclusive<i32>>,
) -> BiasSpec {
    BiasSpec {
        name,
        register,
        default,
        allowed,
        recommended,
    }
}

/// The §4 table, in register order.
pub const IMX636_BIASES: &[BiasSpec] = &[
    bias("pr", 0x1000, 0x7C, None, None),
    bias("fo", 0x1004, 0x53, Some(-150..=200), Some(-35..=55)),
    bias("hpf", 0x100C, 0x00, Some(0..=255), Some(0..=120)),
    bias("diff_on", 0x1010, 0x66, Some(-150..=200), Some(-85..=140)),
    bias("diff", 0x1014, 0x4D, Some(-150..=200), Some(-25..=23)),
    bias("diff_off", 0x1018, 0x49, Some(-150..=200), Some(-35..=190)),
    bias("inv", 0x101C, 0x5B, None, None),
    bias("refr", 0x1020, 0x14, Some(-50..=255), Some(-20..=235)),
    bias("reqpuy", 0x1040, 0x8C, None, None),
    bias("reqpux", 0x1044, 0x7C, None, None),
    bias("sendreqpdy", 0x1048, 0x94, None, None),
    bias("unknown_1", 0x104C, 0x74, None, None),
    bias("unknown_2", 0x1050, 0x51, None, None),
];

/// The user-adjustable biases (the six OpenEB exposes), in register order: the order the
/// driver reads factory values and writes the configuration.
pub fn adjustable() -> impl Iterator<Item = &'static BiasSpec> {
    IMX636_BIASES.iter().filter(|b| b.allowed.is_some())
}

/// Looks a bias up by name; OpenEB's `bias_` prefix (`bias_diff_on`) is accepted too.
pub fn find(name: &str) -> Option<&'static BiasSpec> {
    let short = name.strip_prefix("bias_").unwrap_or(name);
    IMX636_BIASES.iter().find(|b| b.name == short)
}

/// Why an offset is refused.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum BiasError {
    #[error("unknown bias (IMX636 biases: {})", adjustable().map(|b| b.name).collect::<Vec<_>>().join(", "))]
    Unknown,
    #[error("not adjustable (adjustable: {})", adjustable().map(|b| b.name).collect::<Vec<_>>().join(", "))]
    Fixed,
    #[error("offset outside the allowed range {}..={} (offsets are from the factory value)", .0.start(), .0.end())]
    OutOfRange(RangeInclusive<i32>),
    #[error("offset outside the recommended range {}..={} (offsets are from the factory value; `bias_range_check_bypass = true` allows {}..={})", .recommended.start(), .recommended.end(), .allowed.start(), .allowed.end())]
    NotRecommended {
        recommended: RangeInclusive<i32>,
        allowed: RangeInclusive<i32>,
    },
}

/// The byte to write for `offset` from `factory`: checked against the recommended range (the
/// allowed one with `bypass`), then clamped to a byte.
pub fn apply_offset(
    spec: &BiasSpec,
    factory: u8,
    offset: i32,
    bypass: bool,
) -> Result<u8, BiasError> {
    let allowed = spec.allowed.clone().ok_or(BiasError::Fixed)?;
    if !allowed.contains(&offset) {
        return Err(BiasError::OutOfRange(allowed));
    }
    if let (false, Some(recommended)) = (bypass, spec.recommended.clone()) {
        if !recommended.contains(&offset) {
            return Err(BiasError::NotRecommended {
                recommended,
                allowed,
            });
        }
    }
    Ok((factory as i32 + offset).clamp(0, 255) as u8)
}

/// The register value for a bias byte.
pub fn register_value(byte: u8) -> u32 {
    BIAS_CONF | byte as u32
}

/// Checks every offset of `offsets` (names resolved to their short form; `bypass`: against
/// the allowed range instead of the recommended one). Errors name the bias.
pub fn check_offsets(
    offsets: &BTreeMap<String, i32>,
    bypass: bool,
) -> Result<(), (String, i32, BiasError)> {
    for (name, &offset) in offsets {
        let spec = find(name).ok_or_else(|| (name.clone(), offset, BiasError::Unknown))?;
        apply_offset(spec, 0x80, offset, bypass).map_err(|e| (name.clone(), offset, e))?;
    }
    Ok(())
}

/// A line of a `.bias` file that cannot be read (the line number is 1-based).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum BiasFileError {
    #[error("line {line}: `{text}` is not `value % name`")]
    NotValueAndName { line: usize, text: String },
    #[error("line {line}: value `{value}` is not an integer")]
    NotAnInteger { line: usize, value: String },
    #[error("line {line}: unknown bias `{name}`")]
    UnknownBias { line: usize, name: String },
}

/// Reads a Metavision `.bias` file: lines of `value % name` (e.g. `0 % bias_diff`), `#`
/// comments, `%` header lines and blank lines ignored. Values are offsets from the factory values, as in
/// OpenEB's IMX636 files.
pub fn parse_bias_file(text: &str) -> Result<BTreeMap<String, i32>, BiasFileError> {
    let mut out = BTreeMap::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() || line.starts_with('%') {
            continue;
        }
        let (value, name) = line
            .split_once('%')
            .ok_or_else(|| BiasFileError::NotValueAndName {
                line: n + 1,
                text: line.to_string(),
            })?;
        let (value, name) = (value.trim(), name.trim());
        let v: i32 = value.parse().map_err(|_| BiasFileError::NotAnInteger {
            line: n + 1,
            value: value.to_string(),
        })?;
        let spec = find(name).ok_or_else(|| BiasFileError::UnknownBias {
            line: n + 1,
            name: name.to_string(),
        })?;
        out.insert(spec.name.to_string(), v);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_are_checked_and_clamped() {
        let fo = find("bias_fo").unwrap();
        assert_eq!(fo.register, 0x1004);
        assert_eq!(apply_offset(fo, 0x53, 10, false), Ok(0x5D));
        assert_eq!(
            apply_offset(fo, 0x53, -150, true),
            Ok(0),
            "clamped to a byte"
        );
        assert_eq!(apply_offset(fo, 0x53, 200, true), Ok(255));
        assert_eq!(
            apply_offset(fo, 0x53, 201, true),
            Err(BiasError::OutOfRange(-150..=200))
        );
        // OpenEB: outside the recommended range is refused unless the check is bypassed.
        assert_eq!(
            apply_offset(fo, 0x53, 56, false),
            Err(BiasError::NotRecommended {
                recommended: -35..=55,
                allowed: -150..=200
            })
        );
        assert_eq!(apply_offset(fo, 0x53, 56, true), Ok(0x53 + 56));
        let refr = find("refr").unwrap();
        assert_eq!(
            apply_offset(refr, 20, -51, true).unwrap_err().to_string(),
            "offset outside the allowed range -50..=255 (offsets are from the factory value)"
        );
        assert!(apply_offset(refr, 20, -21, false)
            .unwrap_err()
            .to_string()
            .contains("recommended range -20..=235"));
        assert_eq!(
            apply_offset(find("pr").unwrap(), 1, 0, false),
            Err(BiasError::Fixed)
        );
        assert_eq!(register_value(0x4D), 0x11A1_004D);
        assert_eq!(
            adjustable().map(|b| b.name).collect::<Vec<_>>(),
            ["fo", "hpf", "diff_on", "diff", "diff_off", "refr"]
        );
    }

    #[test]
    fn bias_files_read_offsets() {
        let text = "% standard\n0 % bias_diff\n12 % bias_diff_on # comment\n\n-7 % bias_fo\n";
        let b = parse_bias_file(text).unwrap();
        assert_eq!(
            b.into_iter().collect::<Vec<_>>(),
            [
                ("diff".into(), 0),
                ("diff_on".into(), 12),
                ("fo".into(), -7)
            ]
        );
        assert_eq!(
            parse_bias_file("x % bias_fo").unwrap_err().to_string(),
            "line 1: value `x` is not an integer"
        );
        assert_eq!(
            parse_bias_file("1 % bias_nope").unwrap_err(),
            BiasFileError::UnknownBias {
                line: 1,
                name: "bias_nope".into()
            }
        );
    }
}
