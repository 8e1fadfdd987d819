use std::ops::Range;
use std::path::{Path, PathBuf};

use h5::types::{IntSize, TypeDescriptor};
use hdf5_metno as h5;

use super::{EVENTS, HEIGHT, TRIGGERS, T_OFFSET, WIDTH};
use crate::events::{EventBuffer, Geometry, TriggerEvent};
use crate::formats::FormatError;

/// Streaming reader of a DSEC-style HDF5 event file (see the module docs).
///
/// [`Hdf5Reader::open`] checks the layout (datasets present, one-dimensional, integer typed,
/// of equal length) and reads the triggers; [`Hdf5Reader::read_chunk`] then reads the event
/// columns slice by slice, so files of any size stream in constant memory. Every value is
/// checked: a coordinate outside u16 or the geometry, a polarity other than 0/1, a time that
/// steps backwards or overflows is an error naming the dataset, the index and the value.
pub struct Hdf5Reader {
    path: PathBuf,
    /// Keeps the file open while the datasets are read.
    _file: h5::File,
    x: Column,
    y: Column,
    t: Column,
    p: Column,
    len: usize,
    next: usize,
    t_offset: i64,
    last_t: i64,
    geometry: Option<Geometry>,
    triggers: Vec<TriggerEvent>,
}

/// How a column's stored integers are read without loss.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// Any signed or ≤ 32-bit unsigned integer: HDF5 converts it to i64 exactly.
    Int,
    /// u64: read as u64, values above i64::MAX refused.
    U64,
    /// numpy bool (an HDF5 enum FALSE = 0, TRUE = 1).
    Bool,
}

struct Column {
    ds: h5::Dataset,
    /// Full name in the file, e.g. `events/t`, for error messages.
    name: String,
    kind: Kind,
}

impl Column {
    fn open(
        path: &Path,
        group: &h5::Group,
        group_name: &str,
        name: &str,
    ) -> Result<Self, FormatError> {
        let full = format!("{group_name}/{name}");
        let ds = group.dataset(name).map_err(|e| {
            FormatError::unusable(
                path,
                format!("dataset {full} is missing or unreadable: {e}"),
            )
        })?;
        let shape = ds.shape();
        if shape.len() != 1 {
            return Err(FormatError::unusable(
                path,
                format!("dataset {full} has shape {shape:?}: expected one dimension"),
            ));
        }
        let descriptor = ds
            .dtype()
            .and_then(|d| d.to_descriptor())
            .map_err(|e| FormatError::unusable(path, format!("dataset {full}: dtype: {e}")))?;
        let kind = kind_of(&descriptor).ok_or_else(|| {
            FormatError::unusable(
                path,
                format!("dataset {full} has dtype {descriptor}: expected integers"),
            )
        })?;
        Ok(Self {
            ds,
            name: full,
            kind,
        })
    }

    fn len(&self) -> usize {
        self.ds.size()
    }

    /// Values `range` of the column, exactly, as i64.
    fn read(&self, path: &Path, range: Range<usize>) -> Result<Vec<i64>, FormatError> {
        let start = range.start;
        let fail = |e: h5::Error| {
            FormatError::unusable(
                path,
                format!("dataset {}[{}..{}]: {e}", self.name, range.start, range.end),
            )
        };
        match self.kind {
            Kind::Int => Ok(self
                .ds
                .read_slice_1d::<i64, _>(range.clone())
                .map_err(fail)?
                .to_vec()),
            Kind::Bool => Ok(self
                .ds
                .read_slice_1d::<bool, _>(range.clone())
                .map_err(fail)?
                .iter()
                .map(|&b| i64::from(b))
                .collect()),
            Kind::U64 => self
                .ds
                .read_slice_1d::<u64, _>(range.clone())
                .map_err(fail)?
                .iter()
                .enumerate()
                .map(|(i, &v)| {
                    i64::try_from(v).map_err(|_| {
                        FormatError::unusable(
                            path,
                            format!(
                                "{}[{}] = {v}: larger than any time or coordinate can be",
                                self.name,
                                start + i
                            ),
                        )
                    })
                })
                .collect(),
        }
    }
}

fn kind_of(d: &TypeDescriptor) -> Option<Kind> {
    match d {
        TypeDescriptor::Integer(_) => Some(Kind::Int),
        TypeDescriptor::Unsigned(IntSize::U8) => Some(Kind::U64),
        TypeDescriptor::Unsigned(_) => Some(Kind::Int),
        TypeDescriptor::Boolean => Some(Kind::Bool),
        _ => None,
    }
}

impl Hdf5Reader {
    pub fn open(path: &Path) -> Result<Self, FormatError> {
        // A missing file gets the usual I/O message, not HDF5's error stack.
        std::fs::metadata(path).map_err(|e| FormatError::io(path, e))?;
        let file = super::builder()
            .open(path)
            .map_err(|e| FormatError::unusable(path, format!("not a readable HDF5 file: {e}")))?;
        let events = file.group(EVENTS).map_err(|_| {
            FormatError::unusable(
                path,
                "no `events` group: not a DSEC-style event file (expected events/x, events/y, events/t, events/p)",
            )
        })?;
        let [x, y, t, p] = ["x", "y", "t", "p"].map(|n| Column::open(path, &events, EVENTS, n));
        let (x, y, t, p) = (x?, y?, t?, p?);
        let len = t.len();
        for c in [&x, &y, &p] {
            if c.len() != len {
                return Err(FormatError::unusable(
                    path,
                    format!(
                        "dataset {} has {} values but {} has {len}: the event columns must be equally long",
                        c.name,
                        c.len(),
                        t.name
                    ),
                ));
            }
        }
        let t_offset = read_t_offset(path, &file)?;
        let geometry = read_geometry(path, &file)?;
        let triggers = read_triggers(path, &file, t_offset)?;
        Ok(Self {
            path: path.to_path_buf(),
            _file: file,
            x,
            y,
            t,
            p,
            len,
            next: 0,
            t_offset,
            last_t: i64::MIN,
            geometry,
            triggers,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The geometry of the root attributes `width`/`height` (None in DSEC's own files).
    pub fn geometry(&self) -> Option<Geometry> {
        self.geometry
    }

    /// Number of events in the file.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Events read so far.
    pub fn position(&self) -> usize {
        self.next
    }

    /// `t_offset` (0 when the file has none).
    pub fn t_offset(&self) -> i64 {
        self.t_offset
    }

    /// The triggers of the `triggers` group (all of them, read at open; they are few).
    pub fn take_triggers(&mut self) -> Vec<TriggerEvent> {
        std::mem::take(&mut self.triggers)
    }

    /// Sets the geometry events are checked against (for files without one).
    pub fn set_geometry(&mut self, geometry: Option<Geometry>) {
        self.geometry = geometry;
    }

    /// Appends up to `max_records` events; returns how many (0 at the end of the file).
    pub fn read_chunk(
        &mut self,
        max_records: usize,
        events: &mut EventBuffer,
    ) -> Result<usize, FormatError> {
        let range = self.next..self.len.min(self.next.saturating_add(max_records));
        let n = range.len();
        if n == 0 {
            return Ok(0);
        }
        let path = self.path.clone();
        let xs = self.x.read(&path, range.clone())?;
        let ys = self.y.read(&path, range.clone())?;
        let ts = self.t.read(&path, range.clone())?;
        let ps = self.p.read(&path, range.clone())?;
        events.reserve(n);
        for i in 0..n {
            let index = range.start + i;
            let x = coordinate(&path, &self.x.name, index, xs[i])?;
            let y = coordinate(&path, &self.y.name, index, ys[i])?;
            if let Some(g) = self.geometry {
                if !g.contains(x, y) {
                    return Err(FormatError::unusable(
                        &path,
                        format!("event {index}: (x, y) = ({x}, {y}) lies outside the geometry {g}"),
                    ));
                }
            }
            let on = match ps[i] {
                0 => false,
                1 => true,
                v => {
                    return Err(FormatError::unusable(
                        &path,
                        format!(
                            "{}[{index}] = {v}: a polarity is 0 (OFF) or 1 (ON)",
                            self.p.name
                        ),
                    ))
                }
            };
            let t = absolute(&path, &self.t.name, index, ts[i], self.t_offset)?;
            if t < self.last_t {
                return Err(FormatError::unusable(
                    &path,
                    format!(
                        "{}[{index}] = {}: before the previous event's {} (times must be sorted)",
                        self.t.name,
                        ts[i],
                        self.last_t - self.t_offset
                    ),
                ));
            }
            self.last_t = t;
            events.push(x, y, t, on);
        }
        self.next = range.end;
        Ok(n)
    }
}

fn coordinate(path: &Path, name: &str, index: usize, v: i64) -> Result<u16, FormatError> {
    u16::try_from(v).map_err(|_| {
        FormatError::unusable(
            path,
            format!("{name}[{index}] = {v}: not a pixel coordinate (0..=65535)"),
        )
    })
}

/// `t + t_offset`, refusing overflow.
fn absolute(
    path: &Path,
    name: &str,
    index: usize,
    t: i64,
    t_offset: i64,
) -> Result<i64, FormatError> {
    t.checked_add(t_offset).ok_or_else(|| {
        FormatError::unusable(
            path,
            format!("{name}[{index}] = {t}: with t_offset = {t_offset} the time overflows i64 µs"),
        )
    })
}

fn read_t_offset(path: &Path, file: &h5::File) -> Result<i64, FormatError> {
    if !file.link_exists(T_OFFSET) {
        return Ok(0);
    }
    Column::read_scalar(path, file, T_OFFSET)
}

impl Column {
    /// A scalar (or one-element) integer dataset such as `t_offset`.
    fn read_scalar(path: &Path, file: &h5::File, name: &str) -> Result<i64, FormatError> {
        let ds = file
            .dataset(name)
            .map_err(|e| FormatError::unusable(path, format!("dataset {name}: {e}")))?;
        if ds.size() != 1 {
            return Err(FormatError::unusable(
                path,
                format!(
                    "dataset {name} has shape {:?}: expected one value",
                    ds.shape()
                ),
            ));
        }
        let descriptor = ds
            .dtype()
            .and_then(|d| d.to_descriptor())
            .map_err(|e| FormatError::unusable(path, format!("dataset {name}: dtype: {e}")))?;
        let fail = |e: h5::Error| FormatError::unusable(path, format!("dataset {name}: {e}"));
        match kind_of(&descriptor) {
            Some(Kind::Int) => Ok(ds.read_raw::<i64>().map_err(fail)?[0]),
            Some(Kind::U64) => {
                let v = ds.read_raw::<u64>().map_err(fail)?[0];
                i64::try_from(v).map_err(|_| {
                    FormatError::unusable(path, format!("{name} = {v}: larger than i64 µs"))
                })
            }
            _ => Err(FormatError::unusable(
                path,
                format!("dataset {name} has dtype {descriptor}: expected an integer"),
            )),
        }
    }
}

fn read_geometry(path: &Path, file: &h5::File) -> Result<Option<Geometry>, FormatError> {
    let names = file.attr_names().unwrap_or_default();
    let has = |n: &str| names.iter().any(|a| a == n);
    if !has(WIDTH) && !has(HEIGHT) {
        return Ok(None);
    }
    let side = |name: &str| -> Result<u16, FormatError> {
        let v: i64 = file
            .attr(name)
            .and_then(|a| a.read_scalar::<i64>())
            .map_err(|e| {
                FormatError::unusable(
                    path,
                    format!("root attribute {name} (with the other of width/height): {e}"),
                )
            })?;
        u16::try_from(v).ok().filter(|&s| s > 0).ok_or_else(|| {
            FormatError::unusable(
                path,
                format!("root attribute {name} = {v}: expected 1..=65535 pixels"),
            )
        })
    };
    Ok(Some(Geometry::new(side(WIDTH)?, side(HEIGHT)?)))
}

fn read_triggers(
    path: &Path,
    file: &h5::File,
    t_offset: i64,
) -> Result<Vec<TriggerEvent>, FormatError> {
    if !file.link_exists(TRIGGERS) {
        return Ok(Vec::new());
    }
    let group = file
        .group(TRIGGERS)
        .map_err(|e| FormatError::unusable(path, format!("group {TRIGGERS}: {e}")))?;
    let [t, channel, rising] =
        ["t", "channel", "rising"].map(|n| Column::open(path, &group, TRIGGERS, n));
    let (t, channel, rising) = (t?, channel?, rising?);
    let n = t.len();
    for c in [&channel, &rising] {
        if c.len() != n {
            return Err(FormatError::unusable(
                path,
                format!(
                    "dataset {} has {} values but {} has {n}",
                    c.name,
                    c.len(),
                    t.name
                ),
            ));
        }
    }
    let (ts, cs, rs) = (
        t.read(path, 0..n)?,
        channel.read(path, 0..n)?,
        rising.read(path, 0..n)?,
    );
    let mut out = Vec::with_capacity(n);
    let mut last = i64::MIN;
    for i in 0..n {
        let time = absolute(path, &t.name, i, ts[i], t_offset)?;
        if time < last {
            return Err(FormatError::unusable(
                path,
                format!(
                    "{}[{i}] = {}: before the previous trigger (times must be sorted)",
                    t.name, ts[i]
                ),
            ));
        }
        last = time;
        let ch = u8::try_from(cs[i]).map_err(|_| {
            FormatError::unusable(
                path,
                format!("{}[{i}] = {}: not a channel (0..=255)", channel.name, cs[i]),
            )
        })?;
        let edge = match rs[i] {
            0 => false,
            1 => true,
            v => {
                return Err(FormatError::unusable(
                    path,
                    format!(
                        "{}[{i}] = {v}: an edge is 0 (falling) or 1 (rising)",
                        rising.name
                    ),
                ))
            }
        };
        out.push(TriggerEvent {
            t: time,
            channel: ch,
            rising: edge,
        });
    }
    Ok(out)
}
