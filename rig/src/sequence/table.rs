//! The append-only CSV tables of a sequence (`frames.csv`, `triggers.csv`, `losses.csv`): one
//! header line, then one record per `\n`-terminated line.
//!
//! Recovery rule, the same for every table: a record counts only once its line end is on disk.
//! A final fragment without a line end is a torn write and is dropped (and reported); a
//! terminated line that does not parse is corruption and is an error naming the file, byte
//! offset, column and value.
use std::path::Path;
use std::str::FromStr;

use crate::formats::FormatError;

/// The dropped, unterminated last line of a table.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TornLine {
    /// 1-based line number.
    pub line: u64,
    /// Byte offset of the fragment.
    pub offset: u64,
    pub bytes: u64,
}

/// One terminated record line, split at commas.
pub(crate) struct Row<'a> {
    pub path: &'a Path,
    pub line: u64,
    pub offset: u64,
    pub fields: &'a [&'a str],
    pub columns: &'a [&'a str],
}

impl Row<'_> {
    pub fn text(&self, i: usize) -> &str {
        self.fields[i]
    }

    pub fn parse<T: FromStr>(&self, i: usize) -> Result<T, FormatError>
    where
        T::Err: std::fmt::Display,
    {
        let v = self.fields[i].trim();
        v.parse::<T>().map_err(|e| self.invalid(i, e.to_string()))
    }

    /// An empty field is `None`.
    pub fn parse_opt<T: FromStr>(&self, i: usize) -> Result<Option<T>, FormatError>
    where
        T::Err: std::fmt::Display,
    {
        if self.fields[i].trim().is_empty() {
            return Ok(None);
        }
        self.parse(i).map(Some)
    }

    pub fn invalid(&self, i: usize, reason: impl Into<String>) -> FormatError {
        FormatError::invalid(
            self.path,
            self.offset,
            format!("line {} column `{}`", self.line, self.columns[i]),
            self.fields[i],
            reason,
        )
    }
}

/// What reading a table found besides its records.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub(crate) struct TableRead {
    pub rows: u64,
    /// The header line itself is missing or torn (the file was cut right after creation).
    pub header_torn: bool,
    pub torn: Option<TornLine>,
}

/// Reads the table at `path`, checking its header against `columns` and calling `row` for
/// every terminated record line, in order.
pub(crate) fn read(
    path: &Path,
    columns: &[&str],
    mut row: impl FnMut(&Row<'_>) -> Result<(), FormatError>,
) -> Result<TableRead, FormatError> {
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
    let mut out = TableRead::default();
    let header = columns.join(",");
    let mut pos = 0usize;
    let mut line_no = 0u64;
    let mut fields: Vec<&str> = Vec::with_capacity(columns.len());
    while pos < bytes.len() {
        line_no += 1;
        let Some(len) = bytes[pos..].iter().position(|&b| b == b'\n') else {
            if line_no == 1 {
                out.header_torn = true;
            }
            out.torn = Some(TornLine {
                line: line_no,
                offset: pos as u64,
                bytes: (bytes.len() - pos) as u64,
            });
            break;
        };
        let raw = &bytes[pos..pos + len];
        let offset = pos as u64;
        pos += len + 1;
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        let text = std::str::from_utf8(raw).map_err(|e| {
            FormatError::invalid(
                path,
                offset,
                format!("line {line_no}"),
                String::from_utf8_lossy(raw),
                format!("not UTF-8 ({e})"),
            )
        })?;
        if line_no == 1 {
            if text != header {
                return Err(FormatError::invalid(
                    path,
                    0,
                    "header",
                    text,
                    format!("expected the columns `{header}`"),
                ));
            }
            continue;
        }
        fields.clear();
        fields.extend(text.split(','));
        if fields.len() != columns.len() {
            return Err(FormatError::invalid(
                path,
                offset,
                format!("line {line_no}"),
                text,
                format!(
                    "{} fields, expected {} ({header})",
                    fields.len(),
                    columns.len()
                ),
            ));
        }
        row(&Row {
            path,
            line: line_no,
            offset,
            fields: &fields,
            columns,
        })?;
        out.rows += 1;
    }
    if bytes.is_empty() {
        out.header_torn = true;
        out.torn = Some(TornLine {
            line: 1,
            offset: 0,
            bytes: 0,
        });
    }
    Ok(out)
}

/// Makes free text safe for one CSV field: no commas, no line ends.
pub(crate) fn clean_text(s: &str) -> String {
    s.chars()
        .map(|c| match c {
            ',' => ';',
            '\n' | '\r' => ' ',
            c => c,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(text: &[u8]) -> Result<(Vec<Vec<String>>, TableRead), FormatError> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.csv");
        std::fs::write(&p, text).unwrap();
        let mut got = Vec::new();
        let r = read(&p, &["a", "b"], |row| {
            got.push(row.fields.iter().map(|s| s.to_string()).collect());
            row.parse::<i64>(0)?;
            Ok(())
        })?;
        Ok((got, r))
    }

    #[test]
    fn torn_tail_is_dropped_and_reported() {
        let (got, r) = rows(b"a,b\n1,x\n2,y\n3,").unwrap();
        assert_eq!(got.len(), 2);
        assert_eq!(
            r.torn,
            Some(TornLine {
                line: 4,
                offset: 12,
                bytes: 2
            })
        );
        let (got, r) = rows(b"a,b\r\n1,x\r\n").unwrap();
        assert_eq!((got.len(), r.torn), (1, None));
        let (got, r) = rows(b"a,").unwrap();
        assert!(got.is_empty() && r.header_torn);
        let (_, r) = rows(b"").unwrap();
        assert!(r.header_torn);
    }

    #[test]
    fn corruption_inside_is_an_error_naming_the_place() {
        let err = rows(b"a,b\n1,x\nzz,y\n3,z\n").unwrap_err().to_string();
        assert!(
            err.contains("byte 8") && err.contains("line 3 column `a`") && err.contains("\"zz\""),
            "{err}"
        );
        assert!(rows(b"a,c\n").unwrap_err().to_string().contains("header"));
        assert!(rows(b"a,b\n1,2,3\n")
            .unwrap_err()
            .to_string()
            .contains("3 fields"));
        assert_eq!(clean_text("a,b\nc"), "a;b c");
    }
}
