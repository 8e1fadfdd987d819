//! Weight files: safetensors with the network's tensors under the module tree's names
//! (`fusion_decoder.level2.dcn.weight`, …) and metadata that says what they are — the format,
//! the input encoding, and what they were trained on, for how many steps and with which
//! validation score. Loading checks every tensor's name and shape against the network before
//! using any, so a wrong or corrupt file is an error naming the file and the tensor.
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};

use super::input::Encoding;
use super::network::EvShutterNet;
use super::ModelError;

/// The `format` metadata value of our weight files.
pub const FORMAT: &str = "evshutter-net-1";

/// A network and the metadata of the file it came from.
#[derive(Debug)]
pub struct LoadedNet {
    pub net: EvShutterNet,
    pub metadata: BTreeMap<String, String>,
    /// Where it came from (a path, or `built-in weights`).
    pub source: String,
}

/// A network of `encoding` with fresh weights in a [`VarMap`] (for training).
pub fn fresh(encoding: Encoding, varmap: &VarMap) -> Result<EvShutterNet, ModelError> {
    let vb = VarBuilder::from_varmap(varmap, DType::F32, &Device::Cpu);
    Ok(EvShutterNet::new(encoding, vb)?)
}

/// [`fresh`] with every random initial value drawn from `seed` (candle's CPU generator cannot
/// be seeded): weights Kaiming-normal (std √2/√fan-in, candle's default), biases uniform in
/// ±1/√fan-in, and the zero-initialised tensors (flow heads, output head, DCN offsets and
/// masks) left at zero — so a training run is reproducible from its seed.
pub fn fresh_seeded(
    encoding: Encoding,
    varmap: &VarMap,
    seed: u64,
) -> Result<EvShutterNet, ModelError> {
    let net = fresh(encoding, varmap)?;
    let data = varmap.data().lock().expect("varmap lock");
    let shapes: BTreeMap<String, Vec<usize>> = data
        .iter()
        .map(|(k, v)| (k.clone(), v.as_tensor().dims().to_vec()))
        .collect();
    for (name, dims) in &shapes {
        let var = &data[name];
        let zero = var.as_tensor().abs()?.sum_all()?.to_scalar::<f32>()? == 0.0;
        if zero {
            continue;
        }
        let fan_in = |d: &[usize]| d.iter().skip(1).product::<usize>().max(1) as f64;
        let mut rng = crate::synthetic::SplitMix64::new(crate::sim::splitmix64(
            seed ^ name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
                (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
            }),
        ));
        let mut unit = move || rng.next_f64();
        let n: usize = dims.iter().product();
        let values: Vec<f32> = if let Some(stem) = name.strip_suffix("bias") {
            let bound = shapes
                .get(&format!("{stem}weight"))
                .map_or(1.0, |w| 1.0 / fan_in(w).sqrt());
            (0..n)
                .map(|_| ((2.0 * unit() - 1.0) * bound) as f32)
                .collect()
        } else {
            let std = 2f64.sqrt() / fan_in(dims).sqrt();
            (0..n)
                .map(|_| {
                    let (u, v) = (unit().max(1e-300), unit());
                    ((-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos() * std) as f32
                })
                .collect()
        };
        var.set(&Tensor::from_vec(values, dims.as_slice(), &Device::Cpu)?)?;
    }
    drop(data);
    Ok(net)
}

/// Tensor names and shapes the network of `encoding` has.
pub fn expected_tensors(encoding: Encoding) -> Result<BTreeMap<String, Vec<usize>>, ModelError> {
    let vm = VarMap::new();
    fresh(encoding, &vm)?;
    let data = vm.data().lock().expect("varmap lock");
    Ok(data
        .iter()
        .map(|(k, v)| (k.clone(), v.as_tensor().dims().to_vec()))
        .collect())
}

/// Parameters of the network of `encoding`.
pub fn parameter_count(encoding: Encoding) -> Result<usize, ModelError> {
    Ok(expected_tensors(encoding)?
        .values()
        .map(|d| d.iter().product::<usize>())
        .sum())
}

/// The tensors and the metadata of a safetensors file's bytes (weights or checkpoint).
pub(crate) fn open_safetensors<'a>(
    bytes: &'a [u8],
    source: &str,
) -> Result<(safetensors::SafeTensors<'a>, BTreeMap<String, String>), ModelError> {
    let bad = |e: safetensors::SafeTensorError| ModelError::Weights {
        file: source.to_string(),
        why: format!("not a safetensors file: {e}"),
    };
    let st = safetensors::SafeTensors::deserialize(bytes).map_err(bad)?;
    let (_, header) = safetensors::SafeTensors::read_metadata(bytes).map_err(bad)?;
    let metadata = header
        .metadata()
        .clone()
        .unwrap_or_default()
        .into_iter()
        .collect();
    Ok((st, metadata))
}

/// Reads a weights file's bytes (`source` names it in errors).
pub fn load_bytes(bytes: &[u8], source: &str) -> Result<LoadedNet, ModelError> {
    let bad = |why: String| ModelError::Weights {
        file: source.to_string(),
        why,
    };
    let (st, metadata) = open_safetensors(bytes, source)?;
    match metadata.get("format") {
        Some(f) if f == FORMAT => {}
        other => {
            return Err(bad(format!(
                "metadata format = {other:?}: not evshutter network weights (expected {FORMAT:?})"
            )))
        }
    }
    let enc_name = metadata
        .get("encoding")
        .ok_or_else(|| bad("metadata has no encoding".into()))?;
    let encoding = Encoding::parse(enc_name).ok_or_else(|| {
        bad(format!(
            "metadata encoding = {enc_name:?}: expected fnf or linearised"
        ))
    })?;
    let expected = expected_tensors(encoding)?;
    let mut tensors: HashMap<String, Tensor> = HashMap::new();
    for (name, shape) in &expected {
        let view = st
            .tensor(name)
            .map_err(|_| bad(format!("tensor {name} is missing")))?;
        if view.shape() != shape.as_slice() {
            return Err(bad(format!(
                "tensor {name} has shape {:?}, the network needs {shape:?}",
                view.shape()
            )));
        }
        if view.dtype() != safetensors::Dtype::F32 {
            return Err(bad(format!(
                "tensor {name} is {:?}, expected F32",
                view.dtype()
            )));
        }
        let t = Tensor::from_raw_buffer(view.data(), DType::F32, shape, &Device::Cpu)?;
        let finite = t
            .flatten_all()?
            .to_vec1::<f32>()?
            .iter()
            .all(|v| v.is_finite());
        if !finite {
            return Err(bad(format!("tensor {name} holds NaN or infinite values")));
        }
        tensors.insert(name.clone(), t);
    }
    let extra: Vec<String> = st
        .names()
        .into_iter()
        .filter(|n| !expected.contains_key(*n))
        .map(|n| n.to_string())
        .collect();
    if !extra.is_empty() {
        return Err(bad(format!(
            "tensors the network does not have: {}",
            extra.join(", ")
        )));
    }
    let vb = VarBuilder::from_tensors(tensors, DType::F32, &Device::Cpu);
    Ok(LoadedNet {
        net: EvShutterNet::new(encoding, vb)?,
        metadata,
        source: source.to_string(),
    })
}

/// Reads a weights file.
pub fn load_file(path: &Path) -> Result<LoadedNet, ModelError> {
    let bytes = std::fs::read(path).map_err(|e| ModelError::io(path, e))?;
    load_bytes(&bytes, &path.display().to_string())
}

/// The bytes of a weights file: `tensors` under their names, with `metadata` (plus `format`).
pub fn to_bytes(
    tensors: &BTreeMap<String, Tensor>,
    metadata: &BTreeMap<String, String>,
) -> Result<Vec<u8>, ModelError> {
    let mut info: HashMap<String, String> = metadata.clone().into_iter().collect();
    info.insert("format".into(), FORMAT.into());
    safetensors::tensor::serialize(tensors.iter().map(|(k, v)| (k.as_str(), v)), Some(info))
        .map_err(|e| ModelError::Training(format!("serialising weights: {e}")))
}

/// The network tensors of a training [`VarMap`], by name.
pub fn varmap_tensors(varmap: &VarMap) -> BTreeMap<String, Tensor> {
    varmap
        .data()
        .lock()
        .expect("varmap lock")
        .iter()
        .map(|(k, v)| (k.clone(), v.as_tensor().clone()))
        .collect()
}

/// Writes a weights file atomically (temporary file, sync, rename).
pub fn save(
    path: &Path,
    tensors: &BTreeMap<String, Tensor>,
    metadata: &BTreeMap<String, String>,
) -> Result<(), ModelError> {
    let bytes = to_bytes(tensors, metadata)?;
    evshutter_rig::sequence::write_atomic(path, &bytes, evshutter_rig::sequence::Durability::Fsync)
        .map_err(|e| ModelError::Training(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn weights(encoding: Encoding) -> Vec<u8> {
        let vm = VarMap::new();
        fresh(encoding, &vm).unwrap();
        let mut meta = BTreeMap::new();
        meta.insert("encoding".to_string(), encoding.name().to_string());
        to_bytes(&varmap_tensors(&vm), &meta).unwrap()
    }

    #[test]
    fn round_trip_and_clear_errors() {
        let good = weights(Encoding::Fnf);
        let loaded = load_bytes(&good, "good.safetensors").unwrap();
        assert_eq!(loaded.net.encoding(), Encoding::Fnf);
        assert_eq!(loaded.metadata["encoding"], "fnf");

        // Weights of the other encoding under this one's name: the first layer's shape differs.
        let other = weights(Encoding::Linearised);
        let (_, h) = safetensors::SafeTensors::read_metadata(&other).unwrap();
        assert_eq!(h.metadata().as_ref().unwrap()["encoding"], "linearised");
        let mut relabelled = BTreeMap::new();
        relabelled.insert("encoding".to_string(), "fnf".to_string());
        let st = safetensors::SafeTensors::deserialize(&other).unwrap();
        let tensors: BTreeMap<String, Tensor> = st
            .tensors()
            .into_iter()
            .map(|(n, v)| {
                (
                    n,
                    Tensor::from_raw_buffer(v.data(), DType::F32, v.shape(), &Device::Cpu).unwrap(),
                )
            })
            .collect();
        let wrong = to_bytes(&tensors, &relabelled).unwrap();
        let e = load_bytes(&wrong, "wrong.safetensors")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("wrong.safetensors") && e.contains("shape"),
            "{e}"
        );

        let e = load_bytes(&good[..good.len() / 2], "cut.safetensors")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("cut.safetensors") && e.contains("not a safetensors file"),
            "{e}"
        );
        let e = load_bytes(b"garbage", "junk.bin").unwrap_err().to_string();
        assert!(e.contains("junk.bin"), "{e}");
    }
}
