//! `evshutter bench`: run time against error of every correction method over its settings
//! (contrast threshold as a factor of the true one, tile size, skipping on/off) on simulated
//! benchmark scenes, with clean and noisy events.
//!
//! Each scene is simulated for every event sensor through the real pipeline
//! ([`simulate_sensors`]: exact renderer, ESIM-style events, sequence files; the sensors share
//! one render of the scene), its images and events loaded once per sensor, and then
//! every setting corrects it: one untimed run gives the scores (and warms the [`Corrector`]'s
//! buffers), further runs give the best time. Scores are on the sRGB-encoded images against the
//! GS ground truth at the central row's mid-exposure, as `evshutter eval` computes them.
//!
//! None of the model-free methods uses a voxel grid (the representations in
//! `crate::correct::representation` feed learned methods), so voxel bins are not a setting here.
pub mod error;
pub mod output;
pub mod plot;
pub mod scenes;
pub mod simulate;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

pub use error::SuiteError;

pub use output::BenchFolder;
pub use scenes::{benchmark_scenes, select_scenes, BenchScene};
pub use simulate::{simulate, simulate_sensors, Recording};

use crate::bench::evaluate::{frame_events, InputKind};
use crate::correct::alignment::EventToFrame;
use crate::correct::metrics::{for_metrics, ImageScores};
use crate::correct::{
    Contrast, CorrectionInput, Corrector, Denoise, EventModel, Method, MotionOptions, Options,
    Search,
};
use crate::sim::spec::{parse_scene, BuildOptions};

/// Which event sensor a scene was simulated with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Events {
    /// Ideal pixels at C = 0.2.
    Clean,
    /// The `noisy` preset at C = 0.2: threshold mismatch σ = 0.03, 5 Hz shot noise, 0.1 Hz
    /// leak, 100 µs refractory period.
    Noisy,
}

impl Events {
    pub fn name(self) -> &'static str {
        match self {
            Events::Clean => "clean",
            Events::Noisy => "noisy",
        }
    }

    /// The threshold both presets use (the value of ESIM and v2e).
    pub const CONTRAST: f64 = 0.2;

    pub fn recording(self, seed: u64) -> Recording {
        match self {
            Events::Clean => Recording::clean(Self::CONTRAST),
            Events::Noisy => Recording::noisy(Self::CONTRAST, seed),
        }
    }
}

impl std::str::FromStr for Events {
    type Err = SuiteError;

    /// `noisy` or `clean` (surrounding blanks ignored, as in a comma-separated list).
    fn from_str(s: &str) -> Result<Self, SuiteError> {
        match s.trim() {
            "noisy" => Ok(Events::Noisy),
            "clean" => Ok(Events::Clean),
            other => Err(SuiteError::UnknownEvents {
                name: other.to_string(),
            }),
        }
    }
}

/// One method with one choice of its settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Setting {
    pub method: Method,
    /// Which RS image it corrects (`edi` deblurs the blurry one).
    pub input: InputKind,
    /// Contrast threshold given to the method, as a factor of the simulator's true C.
    pub contrast_factor: f32,
    pub tile: usize,
    pub skip: bool,
    /// The motion search of `warp`/`linear` (`previous-search`: [`Search::Exhaustive`], the
    /// search before issue 15, run beside the default to compare).
    pub search: Search,
}

impl Setting {
    fn new(method: Method, input: InputKind) -> Self {
        Self {
            method,
            input,
            contrast_factor: 1.0,
            tile: Options::default().tile,
            skip: true,
            search: Search::default(),
        }
    }

    /// Whether the method reads the contrast threshold (the warping methods do not).
    fn uses_contrast(&self) -> bool {
        matches!(self.method, Method::Integrate | Method::Edi)
    }

    /// What differs from the defaults, e.g. `C×0.8`, `tile 16`, `no skip`.
    pub fn label(&self) -> String {
        let mut parts = Vec::new();
        if self.contrast_factor != 1.0 {
            parts.push(format!("C×{:.1}", self.contrast_factor));
        }
        if self.tile != Options::default().tile {
            parts.push(format!("tile {}", self.tile));
        }
        if !self.skip {
            parts.push("no skip".to_string());
        }
        if self.search == Search::Exhaustive {
            parts.push("previous-search".to_string());
        }
        if parts.is_empty() {
            "default".into()
        } else {
            parts.join(", ")
        }
    }
}

/// The settings benchmarked: per method the defaults, C off by ±20 % (a miscalibrated
/// threshold) where a method reads it, tile sizes 16 and 64, and skipping off; for the
/// warping methods also the previous (exhaustive) motion search, in every run, so that one run
/// shows the speed and accuracy of both.
pub fn settings(quick: bool) -> Vec<Setting> {
    let mut out = vec![
        Setting::new(Method::None, InputKind::Sharp),
        Setting::new(Method::None, InputKind::Blurry),
    ];
    for (method, input) in [
        (Method::Integrate, InputKind::Sharp),
        (Method::Edi, InputKind::Blurry),
        (Method::Warp, InputKind::Sharp),
        (Method::Linear, InputKind::Sharp),
        (Method::Net, InputKind::Sharp),
    ] {
        let base = Setting::new(method, input);
        out.push(base);
        if matches!(method, Method::Warp | Method::Linear) {
            out.push(Setting {
                search: Search::Exhaustive,
                ..base
            });
        }
        // The network has no tiles to size or skip, and never reads C.
        if quick || method == Method::Net {
            continue;
        }
        if base.uses_contrast() {
            for f in [0.8, 1.2] {
                out.push(Setting {
                    contrast_factor: f,
                    ..base
                });
            }
        }
        for tile in [16, 64] {
            out.push(Setting { tile, ..base });
        }
        out.push(Setting {
            skip: false,
            ..base
        });
    }
    out
}

/// [`settings`] of the methods in `methods` only (every method when it is empty); `none`
/// always stays, since every gain is measured against it.
pub fn settings_for(quick: bool, methods: &[Method]) -> Vec<Setting> {
    settings(quick)
        .into_iter()
        .filter(|s| methods.is_empty() || s.method == Method::None || methods.contains(&s.method))
        .collect()
}

/// What [`run`] does.
#[derive(Clone, Debug)]
pub struct BenchConfig {
    /// Frame width of every scene (heights keep each scene's aspect).
    pub width: usize,
    pub events: Vec<Events>,
    pub settings: Vec<Setting>,
    /// Timed runs per setting for `none`, `integrate` and `edi` (best is reported); the
    /// warping methods get a fifth of it, at least one.
    pub repeats: usize,
    /// Seeds of the noisy sensor's randomness (its threshold mismatch and noise events): each
    /// one is a sequence of its own, and means are over scenes and seeds (one seed can flatter
    /// or wrong a method by a dB or two on a scene). Clean events do not depend on the seed.
    pub seeds: Vec<u64>,
    /// Event denoising for every method (see [`crate::correct::denoise`]).
    pub denoise: Denoise,
    /// Weights of `net` (default: the built-in ones).
    pub net_weights: Option<std::path::PathBuf>,
}

/// One setting on one scene.
#[derive(Clone, Debug, Serialize)]
pub struct BenchRow {
    pub scene: String,
    pub events: Events,
    pub setting: Setting,
    pub label: String,
    pub psnr_db: f64,
    pub ssim: f64,
    /// PSNR minus that of `none` on the same scene, events and input.
    pub gain_db: f64,
    /// Best wall time of one correction, ms.
    pub runtime_ms: f64,
    /// On-CPU time of all threads in that best run, ms: unlike the wall time it does not grow
    /// when other processes share the cores.
    pub cpu_ms: f64,
    pub tiles_skipped: usize,
    /// `warp`/`linear`: tiles whose warp the events contradicted (they keep the RS image).
    pub tiles_fallback: usize,
    pub tiles: usize,
    /// The noisy sensor's seed (`None`: clean events, which have none).
    pub seed: Option<u64>,
}

/// The sensors a scene is simulated with: each of `events`, the noisy one once per seed.
fn recordings_of(config: &BenchConfig) -> Vec<(Events, Option<u64>)> {
    config
        .events
        .iter()
        .flat_map(|&events| match events {
            Events::Clean => vec![(events, None)],
            Events::Noisy => config.seeds.iter().map(|&s| (events, Some(s))).collect(),
        })
        .collect()
}

/// Simulates every scene with every event sensor into `work` (one sequence folder each) and
/// scores and times every setting on it. `progress(done, total, what)` after every step.
pub fn run(
    scenes: &[BenchScene],
    config: &BenchConfig,
    work: &Path,
    mut progress: impl FnMut(usize, usize, &str),
) -> Result<Vec<BenchRow>, SuiteError> {
    if config.seeds.is_empty() {
        return Err(SuiteError::NoSeeds);
    }
    let repeated = (1..config.seeds.len()).find(|&i| config.seeds[..i].contains(&config.seeds[i]));
    if let Some(i) = repeated {
        return Err(SuiteError::DuplicateSeed {
            seed: config.seeds[i],
        });
    }
    let sensors = recordings_of(config);
    // With several seeds, each noisy sequence (folder and progress line) names its seed.
    let shown = |seed: Option<u64>| seed.filter(|_| config.seeds.len() > 1);
    let total = scenes.len() * sensors.len() * (1 + config.settings.len());
    let mut done = 0;
    let mut rows = Vec::new();
    for scene in scenes {
        let build = BuildOptions {
            base_dir: scene.base_dir.clone(),
            width: Some(config.width),
            ..BuildOptions::default()
        };
        let built =
            parse_scene(&scene.spec, &scene.name, &build).map_err(|source| SuiteError::Scene {
                name: scene.name.clone(),
                source,
            })?;
        // Every event sensor of the scene in one pass: one render of the scene for all.
        progress(done, total, &format!("simulating {}", scene.name));
        let dirs: Vec<PathBuf> = sensors
            .iter()
            .map(|&(events, seed)| match shown(seed) {
                Some(seed) => work.join(format!("{}-{}-seed{seed}", scene.name, events.name())),
                None => work.join(format!("{}-{}", scene.name, events.name())),
            })
            .collect();
        for dir in &dirs {
            if dir.exists() {
                std::fs::remove_dir_all(dir)
                    .map_err(crate::file_io::FileIoError::at("removing", dir))?;
            }
        }
        let recordings: Vec<Recording> = sensors
            .iter()
            .map(|&(events, seed)| events.recording(seed.unwrap_or(0)))
            .collect();
        let dir_refs: Vec<&Path> = dirs.iter().map(PathBuf::as_path).collect();
        let seqs = simulate_sensors(&built, &scene.name, &recordings, &dir_refs)?;
        for (&(events, seed), seq) in sensors.iter().zip(&seqs) {
            let what = match shown(seed) {
                Some(seed) => format!("{} ({} events, seed {seed})", scene.name, events.name()),
                None => format!("{} ({} events)", scene.name, events.name()),
            };
            done += 1;
            let frame = Loaded::new(seq)?;
            let mut floors: Vec<(InputKind, f64)> = Vec::new();
            for setting in &config.settings {
                progress(
                    done,
                    total,
                    &format!("{what}: {} {}", setting.method, setting.label()),
                );
                let mut row =
                    frame.bench(setting, config.repeats, config.denoise, &config.net_weights)?;
                row.scene = scene.name.clone();
                row.events = events;
                row.seed = seed;
                if setting.method == Method::None {
                    floors.push((setting.input, row.psnr_db));
                }
                rows.push(row);
                done += 1;
            }
            let n = config.settings.len();
            let start = rows.len() - n;
            for row in &mut rows[start..] {
                let floor = floors.iter().find(|(i, _)| *i == row.setting.input);
                row.gain_db = floor.map_or(f64::NAN, |(_, f)| row.psnr_db - f);
            }
        }
    }
    progress(done, total, "done");
    Ok(rows)
}

/// One simulated frame in memory: images, events, timing and event model.
struct Loaded {
    sharp: crate::image::FloatImage,
    blurry: crate::image::FloatImage,
    truth: crate::image::FloatImage,
    t_ref_us: i64,
    timings: [crate::timing::RowTiming; 2],
    events: evshutter_rig::EventBuffer,
    alignment: EventToFrame,
    model: EventModel,
    transfer: crate::image::Transfer,
}

impl Loaded {
    fn new(seq: &crate::sim::output::SimSequence) -> Result<Self, SuiteError> {
        let manifest = seq.sequence().manifest();
        let record = seq.frames().first().ok_or_else(|| SuiteError::NoFrame {
            path: seq.dir().to_path_buf(),
        })?;
        let sharp = seq.read_sharp(0)?;
        let (w, h, _) = sharp.dims();
        let gt = seq.read_gt(0, 0)?;
        let events = frame_events(
            seq,
            &[record.sharp, record.blurry],
            std::slice::from_ref(&gt),
        )?;
        Ok(Self {
            blurry: seq.read_blurry(0)?,
            sharp,
            t_ref_us: gt.0,
            truth: for_metrics(&gt.1, seq.transfer()),
            timings: [record.sharp, record.blurry],
            events,
            alignment: EventToFrame::from_table(
                &manifest.simulation,
                seq.sequence().geometry(),
                w,
                h,
            )?,
            model: EventModel::from_simulation(&manifest.simulation).map_err(|source| {
                SuiteError::Model {
                    path: seq.dir().to_path_buf(),
                    source,
                }
            })?,
            transfer: seq.transfer(),
        })
    }

    fn bench(
        &self,
        s: &Setting,
        repeats: usize,
        denoise: Denoise,
        net_weights: &Option<std::path::PathBuf>,
    ) -> Result<BenchRow, SuiteError> {
        let (rs, timing) = match s.input {
            InputKind::Sharp => (&self.sharp, self.timings[0]),
            InputKind::Blurry => (&self.blurry, self.timings[1]),
        };
        let c = self.model.contrast;
        let input = CorrectionInput {
            rs,
            timing,
            events: self.events.as_slice(),
            t_ref_us: self.t_ref_us,
            contrast: Contrast {
                pos: c.pos * s.contrast_factor,
                neg: c.neg * s.contrast_factor,
            },
            log_eps: self.model.log_eps,
            alignment: &self.alignment,
        };
        let mut corrector = Corrector::new(Options {
            tile: s.tile,
            skip: s.skip,
            denoise: denoise.for_stream(self.model.noise_free),
            net_weights: net_weights.clone(),
            motion: MotionOptions {
                search: s.search,
                ..MotionOptions::default()
            },
            ..Options::default()
        })
        .map_err(|e| SuiteError::correct(s, e))?;
        let first = corrector
            .correct(s.method, &input)
            .map_err(|e| SuiteError::correct(s, e))?;
        let repeats = match s.method {
            Method::Warp | Method::Linear => (repeats / 5).max(1),
            Method::Net => 1,
            _ => repeats.max(1),
        };
        let (mut best, mut best_cpu) = (f64::INFINITY, f64::NAN);
        for _ in 0..repeats {
            let cpu_start = crate::cpu_time::process();
            let start = Instant::now();
            let c = corrector
                .correct(s.method, &input)
                .map_err(|e| SuiteError::correct(s, e))?;
            let wall = start.elapsed().as_secs_f64() * 1e3;
            if wall < best {
                best = wall;
                best_cpu = match (cpu_start, crate::cpu_time::process()) {
                    (Some(a), Some(b)) => b.saturating_sub(a).as_secs_f64() * 1e3,
                    _ => f64::NAN,
                };
            }
            std::hint::black_box(&c);
        }
        let scores = ImageScores::compute(
            s.method.name(),
            &for_metrics(&first.image, self.transfer),
            &self.truth,
            1.0,
        )
        .map_err(|e| SuiteError::Scores {
            setting: format!("{} {}", s.method, s.label()),
            source: e,
        })?;
        Ok(BenchRow {
            scene: String::new(),
            events: Events::Clean,
            setting: *s,
            label: s.label(),
            psnr_db: scores.psnr_db.min(100.0),
            ssim: scores.ssim,
            gain_db: f64::NAN,
            runtime_ms: best,
            cpu_ms: best_cpu,
            tiles_skipped: first.stats.tiles_skipped,
            tiles_fallback: first.stats.motion.as_ref().map_or(0, |m| m.tiles_fallback),
            tiles: first.stats.tiles,
            seed: None,
        })
    }
}

/// Means over scenes (and the noisy sensor's seeds) of one setting with one event sensor.
#[derive(Clone, Debug, Serialize)]
pub struct BenchSummary {
    pub events: Events,
    pub setting: Setting,
    pub label: String,
    /// Rows averaged: the scenes, times the seeds for the noisy sensor.
    pub scenes: usize,
    pub psnr_db: f64,
    pub ssim: f64,
    pub gain_db: f64,
    pub runtime_ms: f64,
}

/// Per (events, setting) means over the scenes, in the order first seen.
pub fn summarise(rows: &[BenchRow]) -> Vec<BenchSummary> {
    let mut out: Vec<BenchSummary> = Vec::new();
    for r in rows {
        if out
            .iter()
            .any(|s| s.events == r.events && s.setting == r.setting)
        {
            continue;
        }
        let sel: Vec<&BenchRow> = rows
            .iter()
            .filter(|x| x.events == r.events && x.setting == r.setting)
            .collect();
        let n = sel.len() as f64;
        let mean = |f: fn(&BenchRow) -> f64| sel.iter().map(|x| f(x)).sum::<f64>() / n;
        out.push(BenchSummary {
            events: r.events,
            setting: r.setting,
            label: r.label.clone(),
            scenes: sel.len(),
            psnr_db: mean(|x| x.psnr_db),
            ssim: mean(|x| x.ssim),
            gain_db: mean(|x| x.gain_db),
            runtime_ms: mean(|x| x.runtime_ms),
        });
    }
    out
}

/// The summary as a text table.
pub fn table(summary: &[BenchSummary]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<7} {:<7} {:<10} {:<16} {:>8} {:>7} {:>8} {:>11}",
        "events", "input", "method", "setting", "PSNR dB", "SSIM", "gain dB", "runtime ms"
    );
    for r in summary {
        let _ = writeln!(
            s,
            "{}",
            columns(
                r.events,
                &r.setting,
                &r.label,
                [r.psnr_db, r.ssim, r.gain_db, r.runtime_ms]
            )
        );
    }
    s
}

/// Every scene's rows as a text table: the scene, the columns of [`table`], and for the
/// warping methods the tiles whose warp the events contradicted (`fb`) of all tiles. Rows of
/// several noisy-sensor seeds are one line, their means (`fb` rounded).
pub fn scene_table(rows: &[BenchRow]) -> String {
    let mut s = String::new();
    let same = |a: &BenchRow, b: &BenchRow| {
        a.scene == b.scene && a.events == b.events && a.setting == b.setting
    };
    for (i, r) in rows.iter().enumerate() {
        if rows[..i].iter().any(|x| same(x, r)) {
            continue;
        }
        let sel: Vec<&BenchRow> = rows[i..].iter().filter(|x| same(x, r)).collect();
        let n = sel.len() as f64;
        let mean = |f: fn(&BenchRow) -> f64| sel.iter().map(|x| f(x)).sum::<f64>() / n;
        let fallback = if matches!(r.setting.method, Method::Warp | Method::Linear) {
            let fb = mean(|x| x.tiles_fallback as f64).round();
            format!("{fb}/{} fb", r.tiles)
        } else {
            String::new()
        };
        let _ = writeln!(
            s,
            "{:<14} {} {:>9}",
            r.scene,
            columns(
                r.events,
                &r.setting,
                &r.label,
                [
                    mean(|x| x.psnr_db),
                    mean(|x| x.ssim),
                    mean(|x| x.gain_db),
                    mean(|x| x.runtime_ms)
                ]
            ),
            fallback
        );
    }
    s
}

/// The columns a summary line and a scene's line share: events, input, method, setting, then
/// PSNR dB, SSIM, gain dB and run time ms.
fn columns(
    events: Events,
    setting: &Setting,
    label: &str,
    [psnr, ssim, gain, ms]: [f64; 4],
) -> String {
    format!(
        "{:<7} {:<7} {:<10} {:<16} {:>8.2} {:>7.4} {:>+8.2} {:>11.2}",
        events.name(),
        setting.input.name(),
        setting.method.name(),
        label,
        psnr,
        ssim,
        gain,
        ms
    )
}

/// Every row as CSV (one line per scene, events and setting).
pub fn csv(rows: &[BenchRow]) -> String {
    let mut s = String::from(
        "scene,events,input,method,contrast_factor,tile,skip,search,psnr_db,ssim,gain_db,runtime_ms,cpu_ms,tiles_skipped,tiles_fallback,tiles,seed\n",
    );
    for r in rows {
        let st = &r.setting;
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{:.4},{:.5},{:.4},{:.4},{:.4},{},{},{},{}",
            r.scene,
            r.events.name(),
            st.input.name(),
            st.method.name(),
            st.contrast_factor,
            st.tile,
            st.skip,
            st.search.name(),
            r.psnr_db,
            r.ssim,
            r.gain_db,
            r.runtime_ms,
            r.cpu_ms,
            r.tiles_skipped,
            r.tiles_fallback,
            r.tiles,
            r.seed.map_or(String::new(), |s| s.to_string())
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Several noisy-sensor seeds: a sequence each (the same rows as a run of that seed alone),
    /// clean events once, summaries and the per-scene table over all seeds.
    #[test]
    fn several_seeds_are_simulated_each_and_averaged() {
        let scenes = select_scenes(benchmark_scenes(None, false), &["translate".into()]).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let config = BenchConfig {
            width: 160,
            events: vec![Events::Noisy, Events::Clean],
            settings: vec![
                Setting::new(Method::None, InputKind::Sharp),
                Setting::new(Method::Integrate, InputKind::Sharp),
            ],
            repeats: 1,
            seeds: vec![1, 2],
            denoise: Denoise::OFFLINE_DEFAULT,
            net_weights: None,
        };
        let rows = run(&scenes, &config, dir.path(), |_, _, _| {}).unwrap();
        let seeds: Vec<(Events, Option<u64>)> = rows.iter().map(|r| (r.events, r.seed)).collect();
        use Events::{Clean, Noisy};
        assert_eq!(
            seeds,
            [
                (Noisy, Some(1)),
                (Noisy, Some(1)),
                (Noisy, Some(2)),
                (Noisy, Some(2))
            ]
            .into_iter()
            .chain([(Clean, None), (Clean, None)])
            .collect::<Vec<_>>()
        );
        // The RS input is the same for every seed; the events, and so the correction, are not.
        assert_eq!(rows[0].psnr_db, rows[2].psnr_db);
        assert_ne!(rows[1].psnr_db, rows[3].psnr_db);
        for name in [
            "translate-noisy-seed1",
            "translate-noisy-seed2",
            "translate-clean",
        ] {
            assert!(
                dir.path().join(name).join("sequence.toml").is_file(),
                "{name}"
            );
        }
        let alone = BenchConfig {
            seeds: vec![2],
            ..config.clone()
        };
        let rows2 = run(&scenes, &alone, &dir.path().join("alone"), |_, _, _| {}).unwrap();
        assert_eq!(rows2[1].psnr_db, rows[3].psnr_db, "seed 2 alone");
        assert_eq!(rows2[1].seed, Some(2));

        let summary = summarise(&rows);
        let integrate = summary
            .iter()
            .find(|s| s.events == Noisy && s.setting.method == Method::Integrate)
            .unwrap();
        assert_eq!(integrate.scenes, 2);
        assert!((integrate.psnr_db - (rows[1].psnr_db + rows[3].psnr_db) / 2.0).abs() < 1e-9);
        let per_scene = scene_table(&rows);
        assert_eq!(per_scene.lines().count(), 4, "{per_scene}");
        assert!(
            per_scene.contains(&format!("{:.2}", integrate.psnr_db)),
            "{per_scene}"
        );
        assert!(csv(&rows).lines().nth(1).unwrap().ends_with(",1"));

        let none = BenchConfig {
            seeds: Vec::new(),
            ..config.clone()
        };
        assert!(matches!(
            run(&scenes, &none, dir.path(), |_, _, _| {}),
            Err(SuiteError::NoSeeds)
        ));
        let twice = BenchConfig {
            seeds: vec![3, 1, 3],
            ..config
        };
        let err = run(&scenes, &twice, dir.path(), |_, _, _| {}).unwrap_err();
        assert!(
            matches!(err, SuiteError::DuplicateSeed { seed: 3 }),
            "{err}"
        );
        assert_eq!(
            err.to_string(),
            "seed 3 is given twice (each seed is a sequence of its own)"
        );
    }

    /// Do no harm on every built-in benchmark scene, with both sensors: `warp` and `linear`
    /// (fast and previous search) never more than 0.5 dB below `none`; and the fast search's
    /// mean gain within 1 dB of the previous one's. Small frames (`bench --quick`'s width), so
    /// that it runs in seconds.
    #[test]
    fn warping_never_loses_to_none_on_the_benchmark_scenes() {
        let dir = tempfile::tempdir().unwrap();
        let mut settings = vec![Setting::new(Method::None, InputKind::Sharp)];
        for method in [Method::Warp, Method::Linear] {
            for search in [Search::Fast, Search::Exhaustive] {
                settings.push(Setting {
                    search,
                    ..Setting::new(method, InputKind::Sharp)
                });
            }
        }
        let config = BenchConfig {
            width: 160,
            events: vec![Events::Noisy, Events::Clean],
            settings,
            repeats: 1,
            seeds: vec![1],
            denoise: Denoise::OFFLINE_DEFAULT,
            net_weights: None,
        };
        let rows = run(
            &benchmark_scenes(None, false),
            &config,
            dir.path(),
            |_, _, _| {},
        )
        .unwrap();
        let describe = |r: &BenchRow| {
            format!(
                "{} {} {} {}: {:+.2} dB",
                r.scene,
                r.events.name(),
                r.setting.method.name(),
                r.label,
                r.gain_db
            )
        };
        let warping: Vec<&BenchRow> = rows
            .iter()
            .filter(|r| r.setting.method != Method::None)
            .collect();
        for r in &warping {
            eprintln!("{}", describe(r));
        }
        let harmful: Vec<String> = warping
            .iter()
            .filter(|r| r.gain_db <= -0.5)
            .map(|r| describe(r))
            .collect();
        assert!(harmful.is_empty(), "{harmful:#?}");
        for method in [Method::Warp, Method::Linear] {
            let mean = |search| {
                let sel: Vec<f64> = rows
                    .iter()
                    .filter(|r| r.setting.method == method && r.setting.search == search)
                    .map(|r| r.gain_db)
                    .collect();
                sel.iter().sum::<f64>() / sel.len() as f64
            };
            let (fast, previous) = (mean(Search::Fast), mean(Search::Exhaustive));
            eprintln!("{method}: mean gain fast {fast:+.2}, previous {previous:+.2} dB");
            assert!(fast > previous - 1.0, "{method}: {fast} vs {previous}");
        }
    }
}
