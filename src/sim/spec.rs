//! Scene specs in TOML: everything a [`Scene`] can be, with errors that name the key.
//!
//! ```toml
//! name = "demo"
//! width = 970                  # pixels
//! height = 625
//! seed = 7                     # seeds every procedural texture and jerky profile (default 0)
//! origin_us = 0                # event-clock time at which motion parameters have their start
//!
//! [background]
//! texture = { kind = "noise", cell = 96, octaves = 6, colour = true, range = [0.02, 0.8] }
//! texels_per_px = 1.0          # texture texels per reference pixel (default 1)
//! texture_offset = [0, 0]      # texel coordinates of the image centre (default 0, 0)
//! [background.motion]          # each of tx, ty (px; the plane slides under the camera),
//!                              # rotation (rad, roll about the image centre), zoom (log2),
//! tx = { profile = "accelerating", velocity = 100, acceleration = 400 }   # tilt_x, tilt_y
//! ty = { profile = "oscillating", amplitude = 12, freq_hz = 3, phase = 0 } # (unitless) is a
//! rotation = 0.02              # number (fixed) or a table with a profile:
//! zoom = { profile = "jerky", velocity = 0, amplitude = 0.05, segment_s = 0.04 }
//!                              # constant: start, velocity
//!                              # accelerating: start, velocity, acceleration
//!                              # oscillating: start, amplitude, freq_hz, phase
//!                              # jerky: start, velocity, amplitude, segment_s, seed
//! [[objects]]
//! name = "box"
//! position = [300, 200]        # image position of its centre at the origin, px
//! depth = 1                    # smaller = nearer (default: the order, 1, 2, …)
//! shape = { kind = "rect", width = 120, height = 80 }  # or ellipse {rx, ry}, circle {radius}, full
//! texture = { kind = "checker", cell = 8, colours = [[0.05, 0.05, 0.05], [0.9, 0.8, 0.2]] }
//! motion = { tx = { velocity = 250 }, rotation = { velocity = 1.5 } }
//!
//! [illumination]
//! ev = { profile = "oscillating", amplitude = 0.5, freq_hz = 2 }   # gain 2^ev
//! ```
//!
//! Texture kinds (defaults in brackets):
//! - `noise`: multi-octave value noise; size [512] texels square, cell [64] texels of the
//!   coarsest octave, octaves [5], persistence [0.6], colour [true], range [[0.02, 0.8]] of
//!   linear light (1st and 99th percentile), seed [derived from the scene seed and the key];
//! - `checker`: size [256], cell [16], colours [[0.05, 0.8]] (size a multiple of 2·cell);
//! - `stripes`: size [256], period [32], axis ["x"] (colour changes along it), colours;
//! - `solid`: colour [0.5];
//! - `waves`: offset [0.5], waves = [{ freq = [fu, fv] cycles/texel, amplitude [0.1],
//!   phase [0] }]: analytic, exactly box-filtered;
//! - `image`: path (relative to the spec file), transfer ["srgb"] or "linear".
//!
//! Raster kinds take `addressing` = "wrap" (default for procedural textures, which tile) or
//! "mirror" (default for images). Colours are linear RGB `[r, g, b]` or one grey number.
//! Unknown keys are errors. A size override ([`BuildOptions::width`]) scales every pixel
//! quantity, so a small render of a scene looks like the full one.
use std::path::{Path, PathBuf};
use std::sync::Arc;

use toml::{Table, Value};

use super::motion::MotionPath;
use super::param::{splitmix64, Param, Profile};
use super::scene::{Illumination, Layer, Object, Scene};
use super::shape::Shape;
use super::texture::{self, Addressing, NoiseParams, Raster, StripeAxis, Texture, Wave, Waves};
use crate::image::Transfer;

/// A spec that cannot make a scene: where it came from, the key (dotted path, `objects[1]`
/// for array items) and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{source_name}: {}{reason}", if key.is_empty() { String::new() } else { format!("{key}: ") })]
pub struct SpecError {
    /// The spec file, or `built-in scene NAME`.
    pub source_name: String,
    /// The key at fault; empty for a TOML syntax error (whose reason gives line and column).
    pub key: String,
    pub reason: String,
}

/// How to build a scene from a spec.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BuildOptions {
    /// Folder that relative image paths are relative to.
    pub base_dir: PathBuf,
    /// Render at this width instead: every pixel quantity (positions, sizes, translations and
    /// their rates) is scaled by `width / spec width`, so the scene looks the same, smaller.
    pub width: Option<usize>,
    /// The height; default: the spec's, scaled like the width.
    pub height: Option<usize>,
    /// Replaces the spec's `seed`.
    pub seed: Option<u64>,
}

/// Reads and builds a spec file (relative image paths are relative to its folder unless
/// `options.base_dir` is set).
pub fn load_scene(path: &Path, options: &BuildOptions) -> Result<Scene, SpecError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| SpecError {
        source_name: name.clone(),
        key: String::new(),
        reason: format!("cannot read: {e}"),
    })?;
    let mut options = options.clone();
    if options.base_dir.as_os_str().is_empty() {
        options.base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    }
    parse_scene(&text, &name, &options)
}

/// Parses and builds a spec; `source_name` is what errors call it.
pub fn parse_scene(
    text: &str,
    source_name: &str,
    options: &BuildOptions,
) -> Result<Scene, SpecError> {
    let table: Table = text.parse().map_err(|e: toml::de::Error| SpecError {
        source_name: source_name.to_string(),
        key: String::new(),
        reason: format!("not valid TOML: {}", e.to_string().trim_end()),
    })?;
    let b = Builder {
        source_name,
        options,
        seed: 0,
        px: 1.0,
    };
    b.scene(&table).map_err(|(key, reason)| SpecError {
        source_name: source_name.to_string(),
        key,
        reason,
    })
}

type Res<T> = Result<T, (String, String)>;

fn err<T>(key: &str, reason: impl Into<String>) -> Res<T> {
    Err((key.to_string(), reason.into()))
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::String(_) => "a string",
        Value::Integer(_) => "an integer",
        Value::Float(_) => "a number",
        Value::Boolean(_) => "a boolean",
        Value::Datetime(_) => "a date",
        Value::Array(_) => "an array",
        Value::Table(_) => "a table",
    }
}

/// A table being read, with its dotted path for errors.
struct Fields<'a> {
    t: &'a Table,
    path: String,
}

impl<'a> Fields<'a> {
    /// Checks that every key of `t` is in `allowed`.
    fn new(t: &'a Table, path: &str, allowed: &[&str]) -> Res<Self> {
        for k in t.keys() {
            if !allowed.contains(&k.as_str()) {
                return err(
                    &join(path, k),
                    format!("unknown key (expected one of: {})", allowed.join(", ")),
                );
            }
        }
        Ok(Self {
            t,
            path: path.to_string(),
        })
    }

    fn key(&self, k: &str) -> String {
        join(&self.path, k)
    }

    fn get(&self, k: &str) -> Option<&'a Value> {
        self.t.get(k)
    }

    fn f64_or(&self, k: &str, default: f64) -> Res<f64> {
        self.get(k).map_or(Ok(default), |v| number(v, &self.key(k)))
    }

    fn f64_req(&self, k: &str) -> Res<f64> {
        match self.get(k) {
            Some(v) => number(v, &self.key(k)),
            None => err(&self.key(k), "missing (a number is required)"),
        }
    }

    fn positive(&self, k: &str, default: Option<f64>) -> Res<f64> {
        let v = match default {
            Some(d) => self.f64_or(k, d)?,
            None => self.f64_req(k)?,
        };
        if v > 0.0 {
            Ok(v)
        } else {
            err(&self.key(k), format!("{v}: must be positive"))
        }
    }

    fn int_or(&self, k: &str, default: i64, min: i64, max: i64) -> Res<i64> {
        let v = match self.get(k) {
            None => default,
            Some(Value::Integer(i)) => *i,
            Some(v) => {
                return err(
                    &self.key(k),
                    format!("expected an integer, got {}", type_name(v)),
                )
            }
        };
        if v < min || v > max {
            return err(&self.key(k), format!("{v}: must be in {min}..={max}"));
        }
        Ok(v)
    }

    fn seed(&self, k: &str) -> Res<Option<u64>> {
        match self.get(k) {
            None => Ok(None),
            Some(Value::Integer(i)) if *i >= 0 => Ok(Some(*i as u64)),
            Some(v) => err(
                &self.key(k),
                format!("expected a non-negative integer, got {v}"),
            ),
        }
    }

    fn bool_or(&self, k: &str, default: bool) -> Res<bool> {
        match self.get(k) {
            None => Ok(default),
            Some(Value::Boolean(b)) => Ok(*b),
            Some(v) => err(
                &self.key(k),
                format!("expected true or false, got {}", type_name(v)),
            ),
        }
    }

    fn str_opt(&self, k: &str) -> Res<Option<&'a str>> {
        match self.get(k) {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s)),
            Some(v) => err(
                &self.key(k),
                format!("expected a string, got {}", type_name(v)),
            ),
        }
    }

    fn table_opt(&self, k: &str) -> Res<Option<&'a Table>> {
        match self.get(k) {
            None => Ok(None),
            Some(Value::Table(t)) => Ok(Some(t)),
            Some(v) => err(
                &self.key(k),
                format!("expected a table, got {}", type_name(v)),
            ),
        }
    }

    fn table_req(&self, k: &str) -> Res<&'a Table> {
        self.table_opt(k)?
            .map_or_else(|| err(&self.key(k), "missing (a table is required)"), Ok)
    }

    fn pair(&self, k: &str, default: Option<(f64, f64)>) -> Res<(f64, f64)> {
        let key = self.key(k);
        let Some(v) = self.get(k) else {
            return default.map_or_else(|| err(&key, "missing (expected [x, y])"), Ok);
        };
        match v.as_array().map(Vec::as_slice) {
            Some([a, b]) => Ok((
                number(a, &format!("{key}[0]"))?,
                number(b, &format!("{key}[1]"))?,
            )),
            _ => err(&key, format!("expected [x, y], got {v}")),
        }
    }

    fn colour_or(&self, k: &str, default: [f32; 3]) -> Res<[f32; 3]> {
        self.get(k).map_or(Ok(default), |v| colour(v, &self.key(k)))
    }
}

fn number(v: &Value, key: &str) -> Res<f64> {
    let x = match v {
        Value::Integer(i) => *i as f64,
        Value::Float(f) => *f,
        _ => return err(key, format!("expected a number, got {}", type_name(v))),
    };
    if x.is_finite() {
        Ok(x)
    } else {
        err(key, format!("{x}: must be finite"))
    }
}

/// Linear RGB `[r, g, b]` or a grey number; non-negative and finite.
fn colour(v: &Value, key: &str) -> Res<[f32; 3]> {
    let c = match v {
        Value::Array(a) if a.len() == 3 => [
            number(&a[0], &format!("{key}[0]"))?,
            number(&a[1], &format!("{key}[1]"))?,
            number(&a[2], &format!("{key}[2]"))?,
        ],
        Value::Integer(_) | Value::Float(_) => [number(v, key)?; 3],
        _ => return err(key, format!("expected [r, g, b] or a grey number, got {v}")),
    };
    for (i, x) in c.iter().enumerate() {
        if *x < 0.0 || *x > f32::MAX as f64 {
            return err(
                &format!("{key}[{i}]"),
                format!("{x}: linear light is in 0..3.4e38"),
            );
        }
    }
    Ok(c.map(|x| x as f32))
}

/// FNV-1a of a key path: the default seed of each seeded element, so adding an object does
/// not change the textures of the others.
fn path_hash(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

struct Builder<'a> {
    source_name: &'a str,
    options: &'a BuildOptions,
    seed: u64,
    /// Pixel-quantity scale (a size override).
    px: f64,
}

impl Builder<'_> {
    fn derive_seed(&self, key: &str, explicit: Option<u64>) -> u64 {
        let local = explicit.map_or_else(|| path_hash(key), splitmix64);
        splitmix64(self.seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ local)
    }

    fn scene(mut self, t: &Table) -> Res<Scene> {
        let f = Fields::new(
            t,
            "",
            &[
                "name",
                "width",
                "height",
                "seed",
                "origin_us",
                "background",
                "objects",
                "illumination",
            ],
        )?;
        let name = f.str_opt("name")?.unwrap_or(self.source_name).to_string();
        if f.get("width").is_none() {
            return err("width", "missing (the image width in pixels is required)");
        }
        if f.get("height").is_none() {
            return err("height", "missing (the image height in pixels is required)");
        }
        let spec_w = f.int_or("width", 1, 1, 16384)?;
        let spec_h = f.int_or("height", 1, 1, 16384)?;
        let (mut width, mut height) = (spec_w as usize, spec_h as usize);
        if let Some(w) = self.options.width {
            self.px = w as f64 / spec_w as f64;
            width = w;
            height = ((spec_h as f64 * self.px).round() as usize).max(1);
        }
        if let Some(h) = self.options.height {
            height = h;
        }
        if width == 0 || height == 0 || width > 16384 || height > 16384 {
            return err(
                "width",
                format!("{width}x{height}: the size must be 1..=16384 on each side"),
            );
        }
        self.seed = match self.options.seed {
            Some(s) => s,
            None => f.seed("seed")?.unwrap_or(0),
        };
        let origin_us = f.int_or("origin_us", 0, -(1 << 60), 1 << 60)?;
        let background = self.layer(
            f.table_req("background")?,
            "background",
            &["texture", "texels_per_px", "texture_offset", "motion"],
        )?;
        let mut objects = Vec::new();
        match f.get("objects") {
            None => {}
            Some(Value::Array(items)) => {
                for (i, item) in items.iter().enumerate() {
                    let key = format!("objects[{i}]");
                    let Value::Table(t) = item else {
                        return err(&key, format!("expected a table, got {}", type_name(item)));
                    };
                    objects.push(self.object(t, &key, i)?);
                }
            }
            Some(v) => {
                return err(
                    "objects",
                    format!(
                        "expected an array of tables ([[objects]]), got {}",
                        type_name(v)
                    ),
                )
            }
        }
        let illumination = match f.table_opt("illumination")? {
            None => Illumination::default(),
            Some(t) => {
                let g = Fields::new(t, "illumination", &["ev"])?;
                Illumination {
                    ev: self.param(g.get("ev"), "illumination.ev", 1.0)?,
                }
            }
        };
        Ok(
            Scene::new(name, width, height, background, objects, illumination)
                .with_origin(origin_us),
        )
    }

    fn layer(&self, t: &Table, path: &str, allowed: &[&str]) -> Res<Layer> {
        let f = Fields::new(t, path, allowed)?;
        let (texture, rescaled) = self.texture(f.table_req("texture")?, &f.key("texture"))?;
        // A texture rasterised at the reduced size already shrank with the scene.
        let texels_per_px =
            f.positive("texels_per_px", Some(1.0))? / if rescaled { 1.0 } else { self.px };
        let texture_offset = f.pair("texture_offset", Some((0.0, 0.0)))?;
        let motion = match f.table_opt("motion")? {
            None => MotionPath::still(),
            Some(m) => self.motion(m, &f.key("motion"))?,
        };
        Ok(Layer {
            texture: Arc::new(texture),
            texels_per_px,
            texture_offset,
            motion,
        })
    }

    fn object(&self, t: &Table, path: &str, index: usize) -> Res<Object> {
        const KEYS: [&str; 8] = [
            "texture",
            "texels_per_px",
            "texture_offset",
            "motion",
            "name",
            "position",
            "depth",
            "shape",
        ];
        let layer = self.layer(t, path, &KEYS)?;
        let f = Fields::new(t, path, &KEYS)?;
        let name = f
            .str_opt("name")?
            .map_or_else(|| format!("object {}", index + 1), str::to_string);
        let (x, y) = f.pair("position", None)?;
        let depth = f.f64_or("depth", (index + 1) as f64)?;
        let shape = match f.table_opt("shape")? {
            None => err(&f.key("shape"), "missing (rect, ellipse, circle or full)")?,
            Some(s) => self.shape(s, &f.key("shape"))?,
        };
        Ok(Object {
            name,
            layer,
            position: (x * self.px, y * self.px),
            shape,
            depth,
        })
    }

    fn shape(&self, t: &Table, path: &str) -> Res<Shape> {
        let kind = Fields::new(t, path, &["kind", "width", "height", "rx", "ry", "radius"])?
            .str_opt("kind")?
            .ok_or_else(|| {
                (
                    join(path, "kind"),
                    "missing (rect, ellipse, circle or full)".to_string(),
                )
            })?;
        let px = self.px;
        Ok(match kind {
            "rect" => {
                let f = Fields::new(t, path, &["kind", "width", "height"])?;
                Shape::Rect {
                    half_w: f.positive("width", None)? * 0.5 * px,
                    half_h: f.positive("height", None)? * 0.5 * px,
                }
            }
            "ellipse" => {
                let f = Fields::new(t, path, &["kind", "rx", "ry"])?;
                Shape::Ellipse {
                    rx: f.positive("rx", None)? * px,
                    ry: f.positive("ry", None)? * px,
                }
            }
            "circle" => {
                let f = Fields::new(t, path, &["kind", "radius"])?;
                let r = f.positive("radius", None)? * px;
                Shape::Ellipse { rx: r, ry: r }
            }
            "full" => {
                Fields::new(t, path, &["kind"])?;
                Shape::Full
            }
            other => err(
                &join(path, "kind"),
                format!("{other:?}: expected rect, ellipse, circle or full"),
            )?,
        })
    }

    fn motion(&self, t: &Table, path: &str) -> Res<MotionPath> {
        let f = Fields::new(
            t,
            path,
            &["tx", "ty", "rotation", "zoom", "tilt_x", "tilt_y"],
        )?;
        let p = |k: &str, scale: f64| self.param(f.get(k), &f.key(k), scale);
        Ok(MotionPath {
            tx: p("tx", self.px)?,
            ty: p("ty", self.px)?,
            rotation: p("rotation", 1.0)?,
            zoom: p("zoom", 1.0)?,
            tilt_x: p("tilt_x", 1.0)?,
            tilt_y: p("tilt_y", 1.0)?,
        })
    }

    /// A parameter: absent (0), a number (fixed) or a profile table; `scale` multiplies every
    /// value (the pixel scale for translations).
    fn param(&self, v: Option<&Value>, path: &str, scale: f64) -> Res<Param> {
        let t = match v {
            None => return Ok(Param::fixed(0.0)),
            Some(Value::Table(t)) => t,
            Some(v) => return Ok(Param::fixed(number(v, path)? * scale)),
        };
        let profile = match t.get("profile") {
            None => "constant",
            Some(Value::String(s)) => s.as_str(),
            Some(v) => {
                return err(
                    &join(path, "profile"),
                    format!("expected a string, got {}", type_name(v)),
                )
            }
        };
        let keys: &[&str] = match profile {
            "constant" => &["profile", "start", "velocity"],
            "accelerating" => &["profile", "start", "velocity", "acceleration"],
            "oscillating" => &["profile", "start", "amplitude", "freq_hz", "phase"],
            "jerky" => &[
                "profile",
                "start",
                "velocity",
                "amplitude",
                "segment_s",
                "seed",
            ],
            other => {
                return err(
                    &join(path, "profile"),
                    format!("{other:?}: expected constant, accelerating, oscillating or jerky"),
                )
            }
        };
        let f = Fields::new(t, path, keys)?;
        let start = f.f64_or("start", 0.0)? * scale;
        let profile = match profile {
            "constant" => Profile::Constant {
                velocity: f.f64_or("velocity", 0.0)? * scale,
            },
            "accelerating" => Profile::Accelerating {
                velocity: f.f64_or("velocity", 0.0)? * scale,
                acceleration: f.f64_req("acceleration")? * scale,
            },
            "oscillating" => Profile::Oscillating {
                amplitude: f.f64_req("amplitude")? * scale,
                freq_hz: f.positive("freq_hz", None)?,
                phase: f.f64_or("phase", 0.0)?,
            },
            _ => Profile::Jerky {
                velocity: f.f64_or("velocity", 0.0)? * scale,
                amplitude: f.f64_req("amplitude")? * scale,
                segment_s: f.positive("segment_s", None)?,
                seed: self.derive_seed(path, f.seed("seed")?),
            },
        };
        Ok(Param { start, profile })
    }

    /// The texture, and whether it was rasterised at the reduced size of a size override
    /// (noise only: it is the expensive one, and a small test scene need not build a large
    /// texture).
    fn texture(&self, t: &Table, path: &str) -> Res<(Texture, bool)> {
        let kind = match t.get("kind") {
            Some(Value::String(s)) => s.as_str(),
            Some(v) => {
                return err(
                    &join(path, "kind"),
                    format!("expected a string, got {}", type_name(v)),
                )
            }
            None => {
                return err(
                    &join(path, "kind"),
                    "missing (noise, checker, stripes, solid, waves or image)",
                )
            }
        };
        let addressing = |f: &Fields<'_>, default: Addressing| -> Res<Addressing> {
            match f.str_opt("addressing")? {
                None => Ok(default),
                Some("wrap") => Ok(Addressing::Wrap),
                Some("mirror") => Ok(Addressing::Mirror),
                Some(o) => err(
                    &f.key("addressing"),
                    format!("{o:?}: expected wrap or mirror"),
                ),
            }
        };
        let dark = [0.05f32; 3];
        let light = [0.8f32; 3];
        let colours = |f: &Fields<'_>| -> Res<([f32; 3], [f32; 3])> {
            match f.get("colours") {
                None => Ok((dark, light)),
                Some(Value::Array(a)) if a.len() == 2 => Ok((
                    colour(&a[0], &format!("{}[0]", f.key("colours")))?,
                    colour(&a[1], &format!("{}[1]", f.key("colours")))?,
                )),
                Some(v) => err(&f.key("colours"), format!("expected two colours, got {v}")),
            }
        };
        let texture = match kind {
            "noise" => {
                let f = Fields::new(
                    t,
                    path,
                    &[
                        "kind",
                        "size",
                        "cell",
                        "octaves",
                        "persistence",
                        "colour",
                        "range",
                        "seed",
                        "addressing",
                    ],
                )?;
                let size = f.int_or("size", 512, 2, 8192)? as usize;
                let cell = f.positive("cell", Some(64.0))?;
                let octaves = f.int_or("octaves", 5, 1, 16)? as u32;
                let persistence = f.positive("persistence", Some(0.6))?;
                if persistence > 1.0 {
                    return err(
                        &f.key("persistence"),
                        format!("{persistence}: must be in (0, 1]"),
                    );
                }
                let (lo, hi) = f.pair("range", Some((0.02, 0.8)))?;
                if !(0.0..=f32::MAX as f64).contains(&lo) || !(lo..=f32::MAX as f64).contains(&hi) {
                    return err(
                        &f.key("range"),
                        format!("[{lo}, {hi}]: need 0 ≤ low ≤ high"),
                    );
                }
                let (size, cell, rescaled) = if self.px < 1.0 {
                    let small = ((size as f64 * self.px).round() as usize).max(16).min(size);
                    (small, cell * small as f64 / size as f64, true)
                } else {
                    (size, cell, false)
                };
                let img = texture::noise(&NoiseParams {
                    size,
                    cell,
                    octaves,
                    persistence,
                    colour: f.bool_or("colour", true)?,
                    range: [lo as f32, hi as f32],
                    seed: self.derive_seed(path, f.seed("seed")?),
                });
                return Ok((
                    Texture::Raster(Raster::new(&img, addressing(&f, Addressing::Wrap)?)),
                    rescaled,
                ));
            }
            "checker" => {
                let f = Fields::new(t, path, &["kind", "size", "cell", "colours", "addressing"])?;
                let size = f.int_or("size", 256, 2, 8192)? as usize;
                let cell = f.int_or("cell", 16, 1, 4096)? as usize;
                if !size.is_multiple_of(2 * cell) {
                    return err(
                        &f.key("size"),
                        format!(
                            "{size}: must be a multiple of 2·cell = {} to tile",
                            2 * cell
                        ),
                    );
                }
                let (a, b) = colours(&f)?;
                Texture::Raster(Raster::new(
                    &texture::checker(size, cell, a, b),
                    addressing(&f, Addressing::Wrap)?,
                ))
            }
            "stripes" => {
                let f = Fields::new(
                    t,
                    path,
                    &["kind", "size", "period", "axis", "colours", "addressing"],
                )?;
                let size = f.int_or("size", 256, 2, 8192)? as usize;
                let period = f.int_or("period", 32, 2, 8192)? as usize;
                if !size.is_multiple_of(period) {
                    return err(
                        &f.key("size"),
                        format!("{size}: must be a multiple of period = {period} to tile"),
                    );
                }
                let axis = match f.str_opt("axis")? {
                    None | Some("x") => StripeAxis::X,
                    Some("y") => StripeAxis::Y,
                    Some(o) => return err(&f.key("axis"), format!("{o:?}: expected x or y")),
                };
                let (a, b) = colours(&f)?;
                Texture::Raster(Raster::new(
                    &texture::stripes(size, period, axis, a, b),
                    addressing(&f, Addressing::Wrap)?,
                ))
            }
            "solid" => {
                let f = Fields::new(t, path, &["kind", "colour"])?;
                Texture::solid(f.colour_or("colour", [0.5; 3])?)
            }
            "waves" => {
                let f = Fields::new(t, path, &["kind", "offset", "waves"])?;
                let offset = f.colour_or("offset", [0.5; 3])?;
                let mut waves = Vec::new();
                match f.get("waves") {
                    None => {}
                    Some(Value::Array(items)) => {
                        for (i, item) in items.iter().enumerate() {
                            let key = format!("{}[{i}]", f.key("waves"));
                            let Value::Table(wt) = item else {
                                return err(
                                    &key,
                                    format!("expected a table, got {}", type_name(item)),
                                );
                            };
                            let g = Fields::new(wt, &key, &["freq", "amplitude", "phase"])?;
                            waves.push(Wave {
                                freq: g.pair("freq", None)?,
                                amplitude: g.colour_or("amplitude", [0.1; 3])?,
                                phase: g.f64_or("phase", 0.0)?,
                            });
                        }
                    }
                    Some(v) => {
                        return err(
                            &f.key("waves"),
                            format!("expected an array of tables, got {}", type_name(v)),
                        )
                    }
                }
                Texture::Waves(Waves { offset, waves })
            }
            "image" => {
                let f = Fields::new(t, path, &["kind", "path", "transfer", "addressing"])?;
                let rel = f
                    .str_opt("path")?
                    .ok_or_else(|| (f.key("path"), "missing (the image file)".to_string()))?;
                let transfer = match f.str_opt("transfer")? {
                    None => Transfer::Srgb,
                    Some(s) => s.parse::<Transfer>().map_err(|e| (f.key("transfer"), e))?,
                };
                let file = self.options.base_dir.join(rel);
                let img = crate::image::io::load(&file, transfer)
                    .map_err(|e| (f.key("path"), e.to_string()))?;
                Texture::Raster(Raster::new(&img, addressing(&f, Addressing::Mirror)?))
            }
            other => {
                return err(
                    &join(path, "kind"),
                    format!("{other:?}: expected noise, checker, stripes, solid, waves or image"),
                )
            }
        };
        Ok((texture, false))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Scene, SpecError> {
        parse_scene(text, "test.toml", &BuildOptions::default())
    }

    const MINIMAL: &str =
        "width = 64\nheight = 32\n[background]\ntexture = { kind = \"solid\", colour = 0.25 }\n";

    #[test]
    fn the_documented_example_parses() {
        let src = include_str!("spec.rs");
        let start = src.find("//! ```toml\n").unwrap() + "//! ```toml\n".len();
        let end = start + src[start..].find("//! ```\n").unwrap();
        let text: String = src[start..end]
            .lines()
            .map(|l| {
                l.strip_prefix("//!")
                    .unwrap_or(l)
                    .strip_prefix(' ')
                    .unwrap_or("")
            })
            .map(|l| format!("{l}\n"))
            .collect();
        let s = parse(&text).unwrap();
        assert_eq!((s.width, s.height, s.objects.len()), (970, 625, 1));
        assert!(!s.is_static());
    }

    #[test]
    fn a_minimal_spec_builds() {
        let s = parse(MINIMAL).unwrap();
        assert_eq!((s.width, s.height), (64, 32));
        assert!(s.is_static());
        assert!(s.objects.is_empty());
    }

    #[test]
    fn errors_name_the_key() {
        let cases: &[(&str, &str, &str)] = &[
            ("height = 32\n[background]\ntexture = { kind = \"solid\" }", "width", "missing"),
            ("width = 0\nheight = 32\n[background]\ntexture = { kind = \"solid\" }", "width", "1..=16384"),
            ("width = 8\nheight = 8\n", "background", "missing"),
            ("width = 8\nheight = 8\nwidht = 3\n[background]\ntexture = { kind = \"solid\" }", "widht", "unknown key"),
            ("width = 8\nheight = 8\n[background]\ntexture = { kind = \"marble\" }", "background.texture.kind", "marble"),
            ("width = 8\nheight = 8\n[background]\ntexture = { kind = \"solid\", colour = [1, -2, 0] }", "background.texture.colour[1]", "-2"),
            ("width = 8\nheight = 8\n[background]\ntexture = { kind = \"solid\" }\nmotion = { tx = { profile = \"wobbly\" } }", "background.motion.tx.profile", "wobbly"),
            ("width = 8\nheight = 8\n[background]\ntexture = { kind = \"solid\" }\nmotion = { tx = { profile = \"oscillating\", amplitude = 3 } }", "background.motion.tx.freq_hz", "missing"),
            ("width = 8\nheight = 8\n[background]\ntexture = { kind = \"solid\" }\nmotion = { ty = { velocity = \"fast\" } }", "background.motion.ty.velocity", "a number"),
            ("width = 8\nheight = 8\n[background]\ntexture = { kind = \"solid\" }\nmotion = { zoom = { profile = \"jerky\", amplitude = 1, segment_s = -1 } }", "background.motion.zoom.segment_s", "positive"),
            ("width = 8\nheight = 8\n[background]\ntexture = { kind = \"checker\", size = 30, cell = 4 }", "background.texture.size", "multiple"),
            ("width = 8\nheight = 8\n[background]\ntexture = { kind = \"solid\" }\n[[objects]]\nposition = [1, 2]\ntexture = { kind = \"solid\" }\nshape = { kind = \"ellipse\", rx = 3 }", "objects[0].shape.ry", "missing"),
            ("width = 8\nheight = 8\n[background]\ntexture = { kind = \"solid\" }\n[[objects]]\ntexture = { kind = \"solid\" }\nshape = { kind = \"full\" }", "objects[0].position", "missing"),
            ("width = 8\nheight = 8\n[background]\ntexture = { kind = \"image\", path = \"/nonexistent/t.png\" }", "background.texture.path", "/nonexistent/t.png"),
            ("width = 8\nheight = 8\n[background]\ntexture = { kind = \"waves\", waves = [{ freq = [0.1] }] }", "background.texture.waves[0].freq", "[x, y]"),
            ("width = 8\nheight = 8\n[illumination]\nev = { profile = \"constant\", velocity = nan }\n[background]\ntexture = { kind = \"solid\" }", "illumination.ev.velocity", "finite"),
        ];
        for (text, key, reason) in cases {
            let e = parse(text).unwrap_err();
            assert_eq!(e.key, *key, "{text}: {e}");
            assert!(e.reason.contains(reason), "{text}: {e}");
            let shown = e.to_string();
            assert!(
                shown.starts_with("test.toml: ") && shown.contains(key),
                "{shown}"
            );
        }
        let e = parse("width = = 3").unwrap_err();
        assert!(e.key.is_empty() && e.reason.contains("TOML"), "{e}");
    }

    #[test]
    fn a_size_override_scales_pixel_quantities() {
        let text = "width = 200\nheight = 100\n[background]\ntexture = { kind = \"solid\" }\nmotion = { tx = { velocity = 100 }, rotation = { velocity = 1 } }\n[[objects]]\nposition = [50, 20]\nshape = { kind = \"circle\", radius = 10 }\ntexture = { kind = \"solid\" }\n";
        let s = parse_scene(
            text,
            "t",
            &BuildOptions {
                width: Some(100),
                ..BuildOptions::default()
            },
        )
        .unwrap();
        assert_eq!((s.width, s.height), (100, 50));
        assert_eq!(s.background.motion.tx, Param::linear(0.0, 50.0));
        assert_eq!(s.background.motion.rotation, Param::linear(0.0, 1.0));
        assert_eq!(s.objects[0].position, (25.0, 10.0));
        assert_eq!(s.objects[0].shape, Shape::Ellipse { rx: 5.0, ry: 5.0 });
        assert_eq!(s.background.texels_per_px, 2.0);
    }
}
