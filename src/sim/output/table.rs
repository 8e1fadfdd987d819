//! The `sim/` tables: `blurry.csv` (the columns of `frames.csv`) and `gt.csv`.
//!
//! Same rules as the sequence's own tables (`docs/format.md` §6): UTF-8, a header line with
//! exactly the column names, one `\n`-terminated record per line, no quoting. A last line
//! without `\n` (a write cut short) is dropped; any other bad line is an error naming the file,
//! byte offset, line, column and value.
use std::path::Path;
use std::str::FromStr;

use evshutter_rig::formats::FormatError;

/// One parsed line.
pub(super) struct Row<'a> {
    path: &'a Path,
    line: u64,
    offset: u64,
    columns: &'a [&'a str],
    fields: Vec<&'a str>,
}

impl Row<'_> {
    pub fn text(&self, i: usize) -> &str {
        self.fields[i].trim()
    }

    pub fn parse<T: FromStr>(&self, i: usize) -> Result<T, FormatError>
    where
        T::Err: std::fmt::Display,
    {
        self.text(i)
            .parse()
            .map_err(|e: T::Err| self.invalid(i, e.to_string()))
    }

    pub fn invalid(&self, i: usize, reason: impl Into<String>) -> FormatError {
        FormatError::invalid(
            self.path,
            self.offset,
            format!("line {} column {}", self.line, self.columns[i]),
            self.text(i),
            reason,
        )
    }

    pub fn line(&self) -> u64 {
        self.line
    }
}

/// Calls `each` for every complete record of the table at `path`. A missing file is an error
/// (these tables are what makes a sequence a simulated one).
pub(super) fn read(
    path: &Path,
    columns: &[&str],
    mut each: impl FnMut(&Row<'_>) -> Result<(), FormatError>,
) -> Result<(), FormatError> {
    let bytes = std::fs::read(path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            FormatError::unusable(
                path,
                "missing: a simulated sequence has sim/blurry.csv and sim/gt.csv (docs/format.md §9)",
            )
        } else {
            FormatError::io(path, e)
        }
    })?;
    let text = std::str::from_utf8(&bytes)
        .map_err(|e| FormatError::invalid(path, e.valid_up_to() as u64, "text", "", "not UTF-8"))?;
    let header = columns.join(",");
    let mut offset = 0u64;
    let mut rest = text;
    let mut line = 0u64;
    while let Some(end) = rest.find('\n') {
        line += 1;
        let raw = &rest[..end];
        let l = raw.strip_suffix('\r').unwrap_or(raw);
        if line == 1 {
            if l != header {
                return Err(FormatError::invalid(
                    path,
                    0,
                    "header",
                    l,
                    format!("expected {header:?}"),
                ));
            }
        } else {
            let fields: Vec<&str> = l.split(',').collect();
            if fields.len() != columns.len() {
                return Err(FormatError::invalid(
                    path,
                    offset,
                    format!("line {line}"),
                    l,
                    format!("{} fields, expected {}", fields.len(), columns.len()),
                ));
            }
            each(&Row {
                path,
                line,
                offset,
                columns,
                fields,
            })?;
        }
        offset += end as u64 + 1;
        rest = &rest[end + 1..];
    }
    if line == 0 {
        return Err(FormatError::unusable(
            path,
            "no header line: the file is empty or torn",
        ));
    }
    Ok(())
}

/// An image path inside `dir/` of the sequence: `dir/<name>.png|exr`, no other folders.
pub(super) fn check_file(file: &str, dir: &str) -> Result<(), String> {
    let name = file
        .strip_prefix(dir)
        .and_then(|r| r.strip_prefix('/'))
        .ok_or_else(|| format!("expected a file under {dir}/"))?;
    if name.is_empty()
        || name.contains(['/', '\\'])
        || name.starts_with('.')
        || !(name.ends_with(".png") || name.ends_with(".exr"))
    {
        return Err(format!("expected {dir}/<name>.png or {dir}/<name>.exr"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torn_lines_are_dropped_and_bad_ones_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("gt.csv");
        let cols = ["a", "b"];
        std::fs::write(&p, "a,b\n1,2\r\n3,4\n5,").unwrap();
        let mut got = Vec::new();
        read(&p, &cols, |r| {
            got.push((r.parse::<i64>(0)?, r.parse::<i64>(1)?));
            Ok(())
        })
        .unwrap();
        assert_eq!(got, vec![(1, 2), (3, 4)]);
        std::fs::write(&p, "a,b\n1,2\n3,x\n").unwrap();
        let e = read(&p, &cols, |r| r.parse::<i64>(1).map(|_| ())).unwrap_err();
        let s = e.to_string();
        assert!(
            s.contains("line 3 column b") && s.contains("\"x\"") && s.contains("byte 8"),
            "{s}"
        );
        std::fs::write(&p, "a,c\n").unwrap();
        assert!(read(&p, &cols, |_| Ok(()))
            .unwrap_err()
            .to_string()
            .contains("header"));
        let missing = read(&dir.path().join("nope.csv"), &cols, |_| Ok(())).unwrap_err();
        assert!(missing.to_string().contains("missing"), "{missing}");
        assert!(check_file("sim/gt/000001_00.png", "sim/gt").is_ok());
        for bad in [
            "sim/gt/../x.png",
            "frames/000001.png",
            "sim/gt/a/b.png",
            "sim/gt/.png",
            "sim/gtx/a.png",
        ] {
            assert!(check_file(bad, "sim/gt").is_err(), "{bad}");
        }
    }
}
