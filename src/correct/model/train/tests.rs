//! Training that must work: the loss falls on a fixed batch, and a run stopped and resumed
//! ends with the same weights as one that never stopped.
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use candle_core::{DType, Device, Tensor};
use candle_nn::VarMap;

use super::*;

fn small(dir: &Path) -> TrainConfig {
    let mut c = TrainConfig::new(dir.to_path_buf());
    c.steps = 6;
    c.batch = 2;
    c.width = 64;
    c.height = 48;
    c.warmup = 2;
    c.validate_every = 1000;
    c.validation_scenes = 1;
    c.progress = false;
    c
}

#[test]
fn fifty_steps_on_a_fixed_batch_lower_the_loss_by_a_third() {
    let mut settings = train_settings(&small(Path::new("unused")));
    settings.width = 64;
    settings.height = 48;
    let batch = fixed_batch(2, 11, &settings, &TextureSet::default()).unwrap();
    let (rs, ev, gt) = batch_tensors(&batch, Encoding::Fnf).unwrap();
    let vm = VarMap::new();
    let net = weights::fresh(Encoding::Fnf, &vm).unwrap();
    let mut opt = optim::AdamW::new(trainable(&vm), 1e-3).unwrap();
    let mut losses = Vec::new();
    for _ in 0..51 {
        let out = net.forward(&rs, &ev).unwrap();
        let (l, parts) = loss::loss(&out, &gt).unwrap();
        losses.push(parts.total);
        let g = l.backward().unwrap();
        opt.step(&g).unwrap();
    }
    let (first, last) = (losses[0], losses[50]);
    assert!(
        last <= 0.7 * first,
        "loss {first:.4} -> {last:.4} after 50 steps (want ≥ 30 % lower)"
    );
}

fn tensors(path: &Path) -> BTreeMap<String, Tensor> {
    let bytes = std::fs::read(path).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    st.tensors()
        .into_iter()
        .map(|(n, v)| {
            (
                n,
                Tensor::from_raw_buffer(v.data(), DType::F32, v.shape(), &Device::Cpu).unwrap(),
            )
        })
        .collect()
}

#[test]
fn a_stopped_and_resumed_run_equals_an_unbroken_one() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let whole = train(&small(a.path()), stop.clone()).unwrap();
    assert_eq!((whole.start_step, whole.end_step), (0, 6));

    let mut first = small(b.path());
    first.max_steps_now = Some(3);
    let part = train(&first, stop.clone()).unwrap();
    assert_eq!(part.end_step, 3);
    // Without --resume an existing run is refused, not overwritten.
    let e = train(&small(b.path()), stop.clone())
        .unwrap_err()
        .to_string();
    assert!(e.contains("--resume"), "{e}");
    let mut rest = small(b.path());
    rest.resume = true;
    let resumed = train(&rest, stop).unwrap();
    assert_eq!((resumed.start_step, resumed.end_step), (3, 6));

    let wa = tensors(&a.path().join("weights.safetensors"));
    let wb = tensors(&b.path().join("weights.safetensors"));
    assert_eq!(wa.len(), wb.len());
    for (name, ta) in &wa {
        let d = crate::correct::model::testing::max_abs_diff(ta, &wb[name]);
        assert!(d <= 1e-6, "{name}: resumed run differs by {d}");
    }
    // The curve has one row per step, none repeated.
    let rows = curve::read(&b.path().join("curve.csv"));
    assert_eq!(
        rows.iter().map(|r| r.step).collect::<Vec<_>>(),
        vec![1, 2, 3, 4, 5, 6]
    );
    assert!(b.path().join("curve.png").is_file());
}
