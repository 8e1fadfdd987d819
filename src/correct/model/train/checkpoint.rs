//! Training checkpoints: the weights, the optimizer's moments and the step in one safetensors
//! file, written atomically, so a killed run resumes from the last one exactly (the data
//! stream is a function of the step, [`super::data`]).
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use candle_core::{DType, Device, Tensor};

use crate::correct::model::ModelError;

pub const FORMAT: &str = "evshutter-train-1";

pub struct Checkpoint {
    pub tensors: BTreeMap<String, Tensor>,
    pub metadata: BTreeMap<String, String>,
}

impl Checkpoint {
    pub fn step(&self) -> Result<u64, ModelError> {
        self.metadata
            .get("step")
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| ModelError::Training("checkpoint metadata has no step".into()))
    }
}

pub fn save(
    path: &Path,
    tensors: &BTreeMap<String, Tensor>,
    metadata: &BTreeMap<String, String>,
) -> Result<(), ModelError> {
    let mut info: HashMap<String, String> = metadata.clone().into_iter().collect();
    info.insert("format".into(), FORMAT.into());
    let bytes =
        safetensors::tensor::serialize(tensors.iter().map(|(k, v)| (k.as_str(), v)), Some(info))
            .map_err(|e| ModelError::Training(format!("serialising checkpoint: {e}")))?;
    evshutter_rig::sequence::write_atomic(path, &bytes, evshutter_rig::sequence::Durability::Fsync)
        .map_err(|e| ModelError::Training(e.to_string()))
}

pub fn load(path: &Path) -> Result<Checkpoint, ModelError> {
    let bytes = std::fs::read(path).map_err(|e| ModelError::io(path, e))?;
    let bad = |why: String| ModelError::Weights {
        file: path.display().to_string(),
        why,
    };
    let (st, metadata) =
        crate::correct::model::weights::open_safetensors(&bytes, &path.display().to_string())?;
    if metadata.get("format").map(String::as_str) != Some(FORMAT) {
        return Err(bad(format!(
            "metadata format = {:?}: not a training checkpoint",
            metadata.get("format")
        )));
    }
    let mut tensors = BTreeMap::new();
    for (name, view) in st.tensors() {
        if view.dtype() != safetensors::Dtype::F32 {
            return Err(bad(format!(
                "tensor {name} is {:?}, expected F32",
                view.dtype()
            )));
        }
        tensors.insert(
            name,
            Tensor::from_raw_buffer(view.data(), DType::F32, view.shape(), &Device::Cpu)?,
        );
    }
    Ok(Checkpoint { tensors, metadata })
}
