//! Training the network in Rust (`evshutter train`): samples from the simulator made on the fly
//! on a second thread ([`data`]), AdamW with warm-up and cosine decay ([`optim`]), the loss of
//! [`loss`], a progress bar, checkpoints every few minutes and on exit ([`checkpoint`]),
//! resume after a kill, validation on held-out textures with the best weights kept
//! ([`validation`]), and the record as CSV + PNG ([`curve`]). Seeds make every run
//! reproducible: sample k of a run is a function of (run seed, k) only.
pub mod checkpoint;
pub mod curve;
pub mod data;
pub mod loss;
pub mod optim;
pub mod validation;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use candle_core::{Device, Tensor, Var};
use candle_nn::VarMap;

use self::data::{make_sample, Sample, SampleSettings, Split, TextureSet, TrefChoice};
use crate::correct::model::input::Encoding;
use crate::correct::model::weights::{self, varmap_tensors};
use crate::correct::model::ModelError;

/// Fresh samples kept for replay.
pub const REPLAY: usize = 256;

/// Everything a training run is.
#[derive(Clone, Debug)]
pub struct TrainConfig {
    pub out: PathBuf,
    pub encoding: Encoding,
    /// Total optimizer steps of the run (the schedule's length).
    pub steps: u64,
    pub batch: usize,
    pub width: usize,
    pub height: usize,
    pub lr: f64,
    pub min_lr: f64,
    pub warmup: u64,
    pub seed: u64,
    pub textures: Option<PathBuf>,
    /// Validate (and keep the best weights) every this many steps.
    pub validate_every: u64,
    pub checkpoint_every: Duration,
    /// Continue from `out/checkpoint.safetensors` when it exists.
    pub resume: bool,
    /// Stop after this many steps in this process (the run can be resumed later).
    pub max_steps_now: Option<u64>,
    pub progress: bool,
    /// Validation scenes ([`validation::SCENES`] by default; fewer in tests).
    pub validation_scenes: u64,
}

impl TrainConfig {
    pub fn new(out: PathBuf) -> Self {
        Self {
            out,
            encoding: Encoding::Fnf,
            steps: 20_000,
            batch: 4,
            width: 128,
            height: 96,
            lr: 4e-4,
            min_lr: 1e-5,
            warmup: 200,
            seed: 1,
            textures: None,
            validate_every: 500,
            checkpoint_every: Duration::from_secs(300),
            resume: false,
            max_steps_now: None,
            progress: true,
            validation_scenes: validation::SCENES,
        }
    }

    /// Learning rate at `step` (0-based): linear warm-up, then cosine to `min_lr`.
    pub fn lr_at(&self, step: u64) -> f64 {
        if step < self.warmup {
            return self.lr * (step + 1) as f64 / self.warmup as f64;
        }
        let t =
            (step - self.warmup) as f64 / (self.steps.saturating_sub(self.warmup)).max(1) as f64;
        self.min_lr
            + 0.5 * (self.lr - self.min_lr) * (1.0 + (std::f64::consts::PI * t.min(1.0)).cos())
    }

    fn check(&self) -> Result<(), ModelError> {
        let bad = |w: &str| Err(ModelError::Training(w.to_string()));
        if self.batch == 0 || self.batch > 64 {
            return bad("batch must be 1..=64");
        }
        if !self.width.is_multiple_of(16)
            || !self.height.is_multiple_of(16)
            || self.width < 32
            || self.height < 32
        {
            return bad("crop width and height must be multiples of 16, at least 32");
        }
        if self.steps == 0 {
            return bad("steps must be positive");
        }
        if !(self.lr > 0.0 && self.min_lr >= 0.0 && self.min_lr <= self.lr) {
            return bad("need lr > 0 and 0 ≤ min_lr ≤ lr");
        }
        Ok(())
    }
}

/// What a run (or this part of it) did.
#[derive(Clone, Debug)]
pub struct TrainReport {
    pub start_step: u64,
    pub end_step: u64,
    pub last_loss: f64,
    pub first_loss: f64,
    pub best_val_psnr: Option<f64>,
    pub elapsed: Duration,
}

/// The seed of training sample `k` of a run.
pub fn sample_seed(run_seed: u64, k: u64) -> u64 {
    crate::sim::splitmix64(run_seed.wrapping_mul(evshutter_rig::rng::GOLDEN_GAMMA) ^ k)
}

/// A batch of samples as tensors: (RS, events, GT).
pub fn batch_tensors(
    batch: &[Sample],
    encoding: Encoding,
) -> Result<(Tensor, Tensor, Tensor), ModelError> {
    let (w, h) = (batch[0].width, batch[0].height);
    let n = batch.len();
    let cat = |f: &dyn Fn(&Sample) -> &Vec<f32>| -> Vec<f32> {
        batch.iter().flat_map(|s| f(s).iter().copied()).collect()
    };
    let dev = Device::Cpu;
    Ok((
        Tensor::from_vec(cat(&|s| &s.rs), (n, 3, h, w), &dev)?,
        Tensor::from_vec(cat(&|s| &s.events), (n, encoding.channels(), h, w), &dev)?,
        Tensor::from_vec(cat(&|s| &s.gt), (n, 3, h, w), &dev)?,
    ))
}

/// The training sample settings of a config.
pub fn train_settings(config: &TrainConfig) -> SampleSettings {
    SampleSettings {
        width: config.width,
        height: config.height,
        split: Split::Train,
        t_ref: TrefChoice::Random,
        encoding: config.encoding,
        keep_linear: false,
    }
}

fn trainable(varmap: &VarMap) -> BTreeMap<String, Var> {
    varmap
        .data()
        .lock()
        .expect("varmap lock")
        .iter()
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect()
}

/// Runs (or resumes) training; `stop` ends it cleanly at the next step (Ctrl-C).
pub fn train(config: &TrainConfig, stop: Arc<AtomicBool>) -> Result<TrainReport, ModelError> {
    config.check()?;
    std::fs::create_dir_all(&config.out).map_err(|e| ModelError::io(&config.out, e))?;
    let textures = TextureSet::from_dir(config.textures.as_deref())?;
    let varmap = VarMap::new();
    let net = weights::fresh_seeded(config.encoding, &varmap, config.seed)?;
    let mut opt = optim::AdamW::new(trainable(&varmap), config.lr)?;
    let ckpt_path = config.out.join("checkpoint.safetensors");
    let curve_path = config.out.join("curve.csv");
    let mut start_step = 0u64;
    let mut best_val: Option<f64> = None;
    if config.resume && ckpt_path.exists() {
        let ck = checkpoint::load(&ckpt_path)?;
        if ck.metadata.get("encoding").map(String::as_str) != Some(config.encoding.name()) {
            return Err(ModelError::Training(format!(
                "{}: checkpoint is for encoding {:?}, this run is {}",
                ckpt_path.display(),
                ck.metadata.get("encoding"),
                config.encoding.name()
            )));
        }
        start_step = ck.step()?;
        best_val = ck
            .metadata
            .get("best_val_psnr_db")
            .and_then(|s| s.parse().ok());
        {
            let data = varmap.data().lock().expect("varmap lock");
            for (name, var) in data.iter() {
                let t = ck.tensors.get(name).ok_or_else(|| {
                    ModelError::Training(format!("{}: lacks tensor {name}", ckpt_path.display()))
                })?;
                var.set(t)?;
            }
        }
        opt.restore(&ck.tensors, start_step)?;
        let rows: Vec<curve::Row> = curve::read(&curve_path)
            .into_iter()
            .filter(|r| r.step <= start_step)
            .collect();
        curve::rewrite(&curve_path, &rows)?;
        tracing::info!("resumed {} at step {start_step}", ckpt_path.display());
    } else if !config.resume && ckpt_path.exists() {
        return Err(ModelError::Training(format!(
            "{} exists: pass --resume to continue it, or choose another folder",
            ckpt_path.display()
        )));
    }
    let end_step = config
        .max_steps_now
        .map_or(config.steps, |n| (start_step + n).min(config.steps));
    let val_set = validation::build(config.encoding, &textures, config.validation_scenes)?;
    let val_none = mean(val_set.iter().map(|v| v.none_psnr));
    let val_best = mean(val_set.iter().map(|v| v.best.1));
    tracing::info!(
        "validation: {} scenes, none {val_none:.2} dB, best model-free {val_best:.2} dB",
        val_set.len()
    );

    // One fresh sample per step comes from a producer thread, in order, through a bounded
    // channel; the rest of each batch is drawn (by the step's seed) from the last REPLAY fresh
    // ones, mirrored at random — a sample costs about half a training step to simulate, so
    // fresh batches would leave the trainer waiting. On resume the replay ring is rebuilt by
    // simulating its samples again: the run is the same as one that never stopped.
    let settings = train_settings(config);
    let mut ring: std::collections::VecDeque<Sample> = std::collections::VecDeque::new();
    let ring_start = start_step.saturating_sub(REPLAY as u64);
    if ring_start < start_step {
        tracing::info!(
            "rebuilding the replay ring: {} samples",
            start_step - ring_start
        );
    }
    for k in ring_start..start_step {
        ring.push_back(make_sample(
            sample_seed(config.seed, k),
            &settings,
            &textures,
        )?);
    }
    let (tx, rx) = crossbeam_channel::bounded::<Result<Sample, ModelError>>(8);
    let producer_stop = Arc::new(AtomicBool::new(false));
    let producer = {
        let settings = settings.clone();
        let textures = textures.clone();
        let seed = config.seed;
        let first = start_step;
        let stop = producer_stop.clone();
        std::thread::spawn(move || {
            let mut k = first;
            while !stop.load(Ordering::Relaxed) {
                let s = make_sample(sample_seed(seed, k), &settings, &textures);
                if tx.send(s).is_err() {
                    break;
                }
                k += 1;
            }
        })
    };

    let bar = if config.progress {
        indicatif::ProgressBar::new(end_step)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} steps, {per_sec}, ETA {eta} {msg}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_position(start_step);
    let started = Instant::now();
    let elapsed_before: f64 = curve::read(&curve_path).last().map_or(0.0, |r| r.elapsed_s);
    let mut last_ckpt = Instant::now();
    let mut first_loss = f64::NAN;
    let mut last_loss = f64::NAN;
    let mut rows: Vec<curve::Row> = curve::read(&curve_path);
    let save_ckpt = |step: u64, best: Option<f64>, opt: &optim::AdamW| -> Result<(), ModelError> {
        let mut tensors = varmap_tensors(&varmap);
        tensors.extend(opt.state());
        let mut meta = run_metadata(config, step);
        if let Some(b) = best {
            meta.insert("best_val_psnr_db".into(), format!("{b:.3}"));
        }
        checkpoint::save(&ckpt_path, &tensors, &meta)?;
        let mut wmeta = run_metadata(config, step);
        wmeta.insert("checkpoint".into(), "latest".into());
        weights::save(
            &config.out.join("weights.safetensors"),
            &varmap_tensors(&varmap),
            &wmeta,
        )
    };
    let mut step = start_step;
    while step < end_step && !stop.load(Ordering::Relaxed) {
        let fresh = rx
            .recv()
            .map_err(|_| ModelError::Training("sample producer stopped".into()))??;
        let mut pick = crate::synthetic::SplitMix64::new(sample_seed(config.seed ^ 0x5eed, step));
        let mut batch = Vec::with_capacity(config.batch);
        for i in 0..config.batch {
            let s = if i == 0 || ring.is_empty() {
                &fresh
            } else {
                &ring[pick.below(ring.len() as u64) as usize]
            };
            batch.push(if pick.next_u64() & 1 == 1 {
                s.flipped()
            } else {
                s.clone()
            });
        }
        ring.push_back(fresh);
        if ring.len() > REPLAY {
            ring.pop_front();
        }
        let (rs, ev, gt) = batch_tensors(&batch, config.encoding)?;
        let lr = config.lr_at(step);
        opt.lr = lr;
        let out = net.forward(&rs, &ev)?;
        let (total, parts) = loss::loss(&out, &gt)?;
        let grads = total.backward()?;
        let norm = opt.step(&grads)?;
        step += 1;
        let l = parts.total as f64;
        if first_loss.is_nan() {
            first_loss = l;
        }
        last_loss = l;
        let mut row = curve::Row {
            step,
            loss: l,
            image: parts.image as f64,
            gradient: parts.gradient as f64,
            warp: parts.warp as f64,
            lr,
            grad_norm: norm,
            elapsed_s: elapsed_before + started.elapsed().as_secs_f64(),
            val: None,
        };
        if step.is_multiple_of(config.validate_every) || step == end_step {
            let v = validation::evaluate(&net, &val_set)?;
            row.val = Some(v);
            if best_val.is_none_or(|b| v.0 > b) {
                best_val = Some(v.0);
                let mut meta = run_metadata(config, step);
                meta.insert("validation_psnr_db".into(), format!("{:.3}", v.0));
                meta.insert("validation_ssim".into(), format!("{:.4}", v.1));
                meta.insert("validation_none_psnr_db".into(), format!("{val_none:.3}"));
                meta.insert(
                    "validation_best_model_free_psnr_db".into(),
                    format!("{val_best:.3}"),
                );
                weights::save(
                    &config.out.join("best.safetensors"),
                    &varmap_tensors(&varmap),
                    &meta,
                )?;
            }
            bar.suspend(|| {
                tracing::info!(
                    "step {step}: loss {l:.4}, validation {:.2} dB / SSIM {:.4} (none {val_none:.2}, best model-free {val_best:.2}; worst gain over none {:+.2} dB)",
                    v.0,
                    v.1,
                    v.2
                )
            });
        }
        curve::append(&curve_path, &row)?;
        rows.push(row);
        bar.set_position(step);
        bar.set_message(format!("loss {l:.4}"));
        if last_ckpt.elapsed() >= config.checkpoint_every {
            save_ckpt(step, best_val, &opt)?;
            curve::plot(&config.out.join("curve.png"), &rows, val_none, val_best)?;
            last_ckpt = Instant::now();
        }
    }
    producer_stop.store(true, Ordering::Relaxed);
    drop(rx);
    let _ = producer.join();
    save_ckpt(step, best_val, &opt)?;
    curve::plot(&config.out.join("curve.png"), &rows, val_none, val_best)?;
    bar.finish_and_clear();
    Ok(TrainReport {
        start_step,
        end_step: step,
        first_loss,
        last_loss,
        best_val_psnr: best_val,
        elapsed: started.elapsed(),
    })
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

/// Metadata every file of a run carries: what it was trained on and how far.
pub fn run_metadata(config: &TrainConfig, step: u64) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert("encoding".into(), config.encoding.name().into());
    m.insert("step".into(), step.to_string());
    m.insert("steps_planned".into(), config.steps.to_string());
    m.insert("batch".into(), config.batch.to_string());
    m.insert("crop".into(), format!("{}x{}", config.width, config.height));
    m.insert("seed".into(), config.seed.to_string());
    m.insert(
        "lr".into(),
        format!(
            "{:e}..{:e} cosine, warm-up {}",
            config.lr, config.min_lr, config.warmup
        ),
    );
    m.insert(
        "trained_on".into(),
        format!(
            "evshutter simulator scenes made on the fly (src/correct/model/train/data.rs): procedural textures{}; validation textures held out: {}",
            if config.textures.is_some() {
                " and ../shared/data/textures photographs"
            } else {
                " only"
            },
            data::VALIDATION_TEXTURES.join(", ")
        ),
    );
    m
}

/// A fixed batch for tests and the overfitting check: `n` samples from seed `seed`.
pub fn fixed_batch(
    n: usize,
    seed: u64,
    settings: &SampleSettings,
    textures: &TextureSet,
) -> Result<Vec<Sample>, ModelError> {
    (0..n as u64)
        .map(|k| make_sample(sample_seed(seed, k), settings, textures))
        .collect()
}

#[cfg(test)]
mod tests;

/// The default textures folder when the shared data is beside the repository.
pub fn default_textures() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/textures");
    p.is_dir().then_some(p)
}
