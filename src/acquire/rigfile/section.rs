//! A TOML table read key by key, collecting every problem instead of stopping at the first.
//!
//! serde's derive stops at the first error and names fields only by their own name; a rig file
//! deserves better: every problem at once, each with its full dotted key, what was expected and
//! what was found, and a "did you mean" for misspelt keys. Each getter registers its key as
//! known, so [`Section::finish`] can report the keys nobody asked for.
use std::str::FromStr;

use toml::{Table, Value};

use super::Problem;

pub(crate) struct Section<'a> {
    path: String,
    table: Option<&'a Table>,
    known: Vec<&'static str>,
    problems: Vec<Problem>,
}

/// "a string \"2ms\"", "an integer 3", … for messages.
fn describe(v: &Value) -> String {
    match v {
        Value::String(s) => format!("the string {s:?}"),
        Value::Integer(i) => format!("the integer {i}"),
        Value::Float(f) => format!("the number {f}"),
        Value::Boolean(b) => format!("{b}"),
        Value::Datetime(d) => format!("the date {d}"),
        Value::Array(_) => "an array".into(),
        Value::Table(_) => "a table".into(),
    }
}

/// Levenshtein distance, for "did you mean".
fn distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

impl<'a> Section<'a> {
    /// The table at `path` (`None`: the section is absent, every getter sees no keys).
    pub fn new(path: &str, table: Option<&'a Table>) -> Self {
        Self {
            path: path.to_string(),
            table,
            known: Vec::new(),
            problems: Vec::new(),
        }
    }

    /// A sub-table of `parent`, or a problem if `key` holds something else.
    pub fn child(parent: &mut Section<'a>, key: &'static str) -> Section<'a> {
        let table = match parent.value(key) {
            None => None,
            Some(Value::Table(t)) => Some(t),
            Some(other) => {
                parent.problem(key, format!("expected a table, found {}", describe(other)));
                None
            }
        };
        Section::new(&parent.key(key), table)
    }

    pub fn is_present(&self) -> bool {
        self.table.is_some()
    }

    /// The full dotted name of `key`.
    pub fn key(&self, key: &str) -> String {
        if self.path.is_empty() {
            key.to_string()
        } else {
            format!("{}.{key}", self.path)
        }
    }

    pub fn problem(&mut self, key: &str, message: impl Into<String>) {
        let key = self.key(key);
        self.problems.push(Problem {
            key,
            message: message.into(),
        });
    }

    pub fn has(&mut self, key: &'static str) -> bool {
        self.value(key).is_some()
    }

    fn value(&mut self, key: &'static str) -> Option<&'a Value> {
        if !self.known.contains(&key) {
            self.known.push(key);
        }
        self.table.and_then(|t| t.get(key))
    }

    fn typed<T>(
        &mut self,
        key: &'static str,
        expected: &str,
        get: impl Fn(&Value) -> Option<T>,
    ) -> Option<T> {
        let v = self.value(key)?;
        match get(v) {
            Some(x) => Some(x),
            None => {
                self.problem(key, format!("expected {expected}, found {}", describe(v)));
                None
            }
        }
    }

    /// Reports a missing required key.
    pub fn required<T>(&mut self, key: &'static str, expected: &str, v: Option<T>) -> Option<T> {
        if v.is_none() && !self.has(key) {
            self.problem(key, format!("missing; expected {expected}"));
        }
        v
    }

    pub fn string(&mut self, key: &'static str, expected: &str) -> Option<String> {
        self.typed(key, expected, |v| v.as_str().map(str::to_string))
    }

    pub fn boolean(&mut self, key: &'static str) -> Option<bool> {
        self.typed(key, "true or false", Value::as_bool)
    }

    pub fn integer(&mut self, key: &'static str, expected: &str) -> Option<i64> {
        self.typed(key, expected, Value::as_integer)
    }

    /// A number; integers are accepted (`exposure_us = 2000`).
    pub fn number(&mut self, key: &'static str, expected: &str) -> Option<f64> {
        self.typed(key, expected, |v| {
            v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
        })
    }

    /// A number > 0 (finite).
    pub fn positive(&mut self, key: &'static str, unit: &str) -> Option<f64> {
        let expected = format!("a positive number ({unit})");
        let v = self.number(key, &expected)?;
        if v.is_finite() && v > 0.0 {
            Some(v)
        } else {
            self.problem(key, format!("expected {expected}, found {v}"));
            None
        }
    }

    /// An integer in `lo..=hi`.
    pub fn ranged(&mut self, key: &'static str, lo: i64, hi: i64, unit: &str) -> Option<i64> {
        let expected = format!("an integer in {lo}..={hi} ({unit})");
        let v = self.integer(key, &expected)?;
        if (lo..=hi).contains(&v) {
            Some(v)
        } else {
            self.problem(key, format!("expected {expected}, found {v}"));
            None
        }
    }

    /// A string parsed with `FromStr`; the parse error's text says what is accepted.
    pub fn parsed<T: FromStr>(&mut self, key: &'static str, expected: &str) -> Option<T>
    where
        T::Err: std::fmt::Display,
    {
        let s = self.string(key, expected)?;
        match s.parse() {
            Ok(v) => Some(v),
            Err(e) => {
                self.problem(key, e.to_string());
                None
            }
        }
    }

    /// One of `choices` (case-insensitive), returned as the choice's index.
    pub fn choice(&mut self, key: &'static str, choices: &[&str]) -> Option<usize> {
        let expected = format!("one of {}", quoted(choices));
        let s = self.string(key, &expected)?;
        match choices
            .iter()
            .position(|c| c.eq_ignore_ascii_case(s.trim()))
        {
            Some(i) => Some(i),
            None => {
                self.problem(key, format!("expected {expected}, found {s:?}"));
                None
            }
        }
    }

    /// A table of integers (e.g. bias offsets), by key.
    pub fn integer_table(&mut self, key: &'static str, expected: &str) -> Vec<(String, i64)> {
        let Some(v) = self.value(key) else {
            return Vec::new();
        };
        let Some(t) = v.as_table() else {
            self.problem(
                key,
                format!("expected a table of {expected}, found {}", describe(v)),
            );
            return Vec::new();
        };
        let mut out = Vec::new();
        for (name, value) in t {
            match value.as_integer() {
                Some(i) => out.push((name.clone(), i)),
                None => self.problem(
                    &format!("{key}.{name}"),
                    format!("expected {expected}, found {}", describe(value)),
                ),
            }
        }
        out
    }

    /// The problems found, plus one per key no getter asked for.
    pub fn finish(mut self) -> Vec<Problem> {
        if let Some(t) = self.table {
            let mut known = self.known.clone();
            known.sort_unstable();
            for k in t.keys() {
                if self.known.contains(&k.as_str()) {
                    continue;
                }
                // Close to a key, or to a key without its unit (`exposure` for `exposure_us`).
                let near = known
                    .iter()
                    .map(|c| (distance(k, c).min(distance(k, strip_unit(c))), *c))
                    .filter(|(d, _)| *d <= 2)
                    .min();
                let hint = match near {
                    Some((_, c)) => format!("did you mean `{c}`?"),
                    None => format!("expected one of {}", quoted(&known)),
                };
                self.problem(k, format!("unknown key; {hint}"));
            }
        }
        self.problems
    }
}

/// `exposure_us` → `exposure`: the unit suffixes keys carry.
fn strip_unit(key: &str) -> &str {
    ["_us", "_hz", "_db", "_s"]
        .iter()
        .find_map(|u| key.strip_suffix(u))
        .unwrap_or(key)
}

pub(crate) fn quoted(names: &[&str]) -> String {
    names
        .iter()
        .map(|n| format!("`{n}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edit_distance() {
        assert_eq!(distance("exposure_us", "exposure_us"), 0);
        assert_eq!(distance("exposre_us", "exposure_us"), 1);
        assert_eq!(distance("", "abc"), 3);
        assert_eq!(distance("kitten", "sitting"), 3);
    }
}
