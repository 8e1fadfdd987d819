//! The manifest's `[simulation]` table: how a simulated sequence was made.
use std::path::Path;

use evshutter_rig::formats::FormatError;
use toml::{Table, Value};

/// Everything `[simulation]` records (`docs/format.md` §9). Equal seeds and inputs give
/// byte-identical sequences, so these values are enough to remake one.
#[derive(Clone, Debug, PartialEq)]
pub struct SimulationInfo {
    /// `"evshutter simulate"` and its version.
    pub generator: String,
    /// Built-in scene name or spec file; for a GS folder, the folder (as `source_frames`).
    pub scene: String,
    /// At most `i64::MAX` (TOML integers are signed).
    pub seed: u64,
    /// Nominal contrast thresholds C+ and C− (log-intensity units).
    pub contrast_pos: f64,
    pub contrast_neg: f64,
    /// Per-pixel threshold mismatch σ.
    pub threshold_sigma: f64,
    pub refractory_us: i64,
    /// Noise rates per pixel (0 = off).
    pub shot_noise_hz: f64,
    pub leak_hz: f64,
    /// ε in log(I + ε) of linear intensity.
    pub log_eps: f64,
    /// Exposure of `sim/blurry`, µs.
    pub blurry_exposure_us: i64,
    /// Row-major homography mapping event pixels to frame pixels; `None` = identity with equal
    /// sizes.
    pub event_to_frame: Option<[f64; 9]>,
    /// The GS frames a sequence was simulated from (`None` for a scene).
    pub source_frames: Option<SourceFrames>,
}

/// Where a sequence simulated from real GS frames came from and how it was interpolated
/// (`[simulation]` keys `source_frames`, `source_timestamps`, `source_frame_count`,
/// `interpolation`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SourceFrames {
    /// The folder of GS frames.
    pub folder: String,
    /// The timestamps file.
    pub timestamps: String,
    /// GS frames in the folder.
    pub frames: u64,
    /// `adaptive:PX,max_steps=N` or `fixed:N` (`Interpolation`'s text form).
    pub interpolation: String,
}

impl SimulationInfo {
    /// This program as the generator, the rest as given.
    pub fn generator_name() -> String {
        concat!("evshutter simulate ", env!("CARGO_PKG_VERSION")).to_string()
    }

    /// What a simulation by this program records: its event model from `events`, the blurry
    /// exposure and the event → frame homography; no source frames (set them for a
    /// simulation from GS frames).
    pub fn of_simulation(
        scene: String,
        events: &crate::sim::events::EventSimConfig,
        blurry_exposure_us: i64,
        event_to_frame: Option<[f64; 9]>,
    ) -> Self {
        Self {
            generator: Self::generator_name(),
            scene,
            seed: events.seed,
            contrast_pos: events.contrast_pos,
            contrast_neg: events.contrast_neg,
            threshold_sigma: events.threshold_sigma,
            refractory_us: events.refractory_us,
            shot_noise_hz: events.shot_noise_hz,
            leak_hz: events.leak_hz,
            log_eps: events.log_eps,
            blurry_exposure_us,
            event_to_frame,
            source_frames: None,
        }
    }

    /// The event model's real-valued keys of `[simulation]` with their values.
    fn float_keys(&self) -> [(&'static str, f64); 6] {
        [
            ("contrast_pos", self.contrast_pos),
            ("contrast_neg", self.contrast_neg),
            ("threshold_sigma", self.threshold_sigma),
            ("shot_noise_hz", self.shot_noise_hz),
            ("leak_hz", self.leak_hz),
            ("log_eps", self.log_eps),
        ]
    }

    /// The `[simulation]` table.
    pub fn to_table(&self) -> Table {
        let mut t = Table::new();
        t.insert("generator".into(), Value::String(self.generator.clone()));
        t.insert("scene".into(), Value::String(self.scene.clone()));
        t.insert("seed".into(), Value::Integer(self.seed as i64));
        for (k, v) in self.float_keys() {
            t.insert(k.into(), Value::Float(v));
        }
        t.insert("refractory_us".into(), Value::Integer(self.refractory_us));
        t.insert(
            "blurry_exposure_us".into(),
            Value::Integer(self.blurry_exposure_us),
        );
        if let Some(h) = self.event_to_frame {
            t.insert(
                "event_to_frame".into(),
                Value::Array(h.iter().map(|&v| Value::Float(v)).collect()),
            );
        }
        if let Some(src) = &self.source_frames {
            t.insert("source_frames".into(), Value::String(src.folder.clone()));
            t.insert(
                "source_timestamps".into(),
                Value::String(src.timestamps.clone()),
            );
            t.insert(
                "source_frame_count".into(),
                Value::Integer(src.frames.min(i64::MAX as u64) as i64),
            );
            t.insert(
                "interpolation".into(),
                Value::String(src.interpolation.clone()),
            );
        }
        t
    }

    /// Checks the values a sequence can hold; errors name `[simulation]` and the key.
    pub fn validate(&self, path: &Path) -> Result<(), FormatError> {
        let bad = |key: &str, value: &dyn ToString, reason: &str| {
            Err(FormatError::invalid(
                path,
                0,
                format!("simulation.{key}"),
                value.to_string(),
                reason,
            ))
        };
        if self.seed > i64::MAX as u64 {
            return bad(
                "seed",
                &self.seed,
                "must be ≤ 2^63 − 1 (TOML integers are signed)",
            );
        }
        for (k, v) in self.float_keys() {
            if !(v.is_finite() && v >= 0.0) {
                return bad(k, &v, "must be a finite number ≥ 0");
            }
        }
        if self.refractory_us < 0 {
            return bad("refractory_us", &self.refractory_us, "must be ≥ 0");
        }
        if self.blurry_exposure_us < 0 {
            return bad(
                "blurry_exposure_us",
                &self.blurry_exposure_us,
                "must be ≥ 0",
            );
        }
        if let Some(h) = &self.event_to_frame {
            if h.iter().any(|v| !v.is_finite()) {
                return bad(
                    "event_to_frame",
                    &format!("{h:?}"),
                    "must be 9 finite numbers",
                );
            }
        }
        Ok(())
    }

    /// Reads `[simulation]`; `path` (the manifest) is named in errors.
    pub fn from_table(t: &Table, path: &Path) -> Result<Self, FormatError> {
        let missing = |key: &str, what: &str| {
            FormatError::invalid(
                path,
                0,
                format!("simulation.{key}"),
                "",
                format!(
                    "missing or not {what}: this is not a simulated sequence, or it is damaged"
                ),
            )
        };
        let text = |key: &str| -> Result<String, FormatError> {
            t.get(key)
                .and_then(Value::as_str)
                .map(str::to_string)
                .ok_or_else(|| missing(key, "a string"))
        };
        let int = |key: &str| -> Result<i64, FormatError> {
            t.get(key)
                .and_then(Value::as_integer)
                .ok_or_else(|| missing(key, "an integer"))
        };
        let num = |key: &str| -> Result<f64, FormatError> {
            match t.get(key) {
                Some(Value::Float(f)) => Ok(*f),
                Some(Value::Integer(i)) => Ok(*i as f64),
                _ => Err(missing(key, "a number")),
            }
        };
        let seed = int("seed")?;
        if seed < 0 {
            return Err(FormatError::invalid(
                path,
                0,
                "simulation.seed",
                seed,
                "must be ≥ 0",
            ));
        }
        let event_to_frame = match t.get("event_to_frame") {
            None => None,
            Some(Value::Array(a)) if a.len() == 9 => {
                let mut h = [0.0; 9];
                for (i, v) in a.iter().enumerate() {
                    h[i] = match v {
                        Value::Float(f) => *f,
                        Value::Integer(n) => *n as f64,
                        _ => return Err(missing("event_to_frame", "9 numbers")),
                    };
                }
                Some(h)
            }
            Some(_) => return Err(missing("event_to_frame", "9 numbers")),
        };
        let source_frames = match t.get("source_frames") {
            None => None,
            Some(_) => {
                let frames = int("source_frame_count")?;
                if frames < 0 {
                    return Err(FormatError::invalid(
                        path,
                        0,
                        "simulation.source_frame_count",
                        frames,
                        "must be ≥ 0",
                    ));
                }
                Some(SourceFrames {
                    folder: text("source_frames")?,
                    timestamps: text("source_timestamps")?,
                    frames: frames as u64,
                    interpolation: text("interpolation")?,
                })
            }
        };
        let info = Self {
            generator: text("generator")?,
            scene: text("scene")?,
            seed: seed as u64,
            contrast_pos: num("contrast_pos")?,
            contrast_neg: num("contrast_neg")?,
            threshold_sigma: num("threshold_sigma")?,
            refractory_us: int("refractory_us")?,
            shot_noise_hz: num("shot_noise_hz")?,
            leak_hz: num("leak_hz")?,
            log_eps: num("log_eps")?,
            blurry_exposure_us: int("blurry_exposure_us")?,
            event_to_frame,
            source_frames,
        };
        info.validate(path)?;
        Ok(info)
    }
}
