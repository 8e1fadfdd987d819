//! AdamW (Loshchilov & Hutter) whose moments can be saved and restored, so a killed training
//! run resumes exactly where its checkpoint left it (candle-nn's AdamW keeps them private).
//! Gradients are clipped to a global norm first (a bad batch cannot wreck the weights).
use std::collections::BTreeMap;

use candle_core::backprop::GradStore;
use candle_core::{Result, Tensor, Var};

pub struct AdamW {
    /// (name, parameter, first moment, second moment), sorted by name.
    vars: Vec<(String, Var, Tensor, Tensor)>,
    pub step: u64,
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    pub weight_decay: f64,
    pub clip_norm: f64,
}

impl AdamW {
    pub fn new(vars: BTreeMap<String, Var>, lr: f64) -> Result<Self> {
        let vars = vars
            .into_iter()
            .map(|(name, var)| {
                let m = var.as_tensor().zeros_like()?;
                let v = var.as_tensor().zeros_like()?;
                Ok((name, var, m, v))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            vars,
            step: 0,
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 1e-4,
            clip_norm: 1.0,
        })
    }

    /// One update; returns the gradient norm before clipping.
    pub fn step(&mut self, grads: &GradStore) -> Result<f64> {
        let mut sq = 0f64;
        for (_, var, _, _) in &self.vars {
            if let Some(g) = grads.get(var) {
                sq += g.sqr()?.sum_all()?.to_scalar::<f32>()? as f64;
            }
        }
        let norm = sq.sqrt();
        let scale = if norm > self.clip_norm && norm.is_finite() {
            self.clip_norm / norm
        } else {
            1.0
        };
        if !norm.is_finite() {
            // A non-finite gradient: skip the update rather than poison the weights.
            return Ok(norm);
        }
        self.step += 1;
        let t = self.step as i32;
        let (b1, b2) = (self.beta1, self.beta2);
        let c1 = 1.0 / (1.0 - b1.powi(t));
        let c2 = 1.0 / (1.0 - b2.powi(t));
        for (_, var, m, v) in self.vars.iter_mut() {
            let Some(g) = grads.get(var) else { continue };
            let g = (g * scale)?;
            *m = ((&*m * b1)? + (&g * (1.0 - b1))?)?;
            *v = ((&*v * b2)? + (g.sqr()? * (1.0 - b2))?)?;
            let update = ((&*m * c1)? / ((&*v * c2)?.sqrt()? + self.eps)?)?;
            let theta =
                ((var.as_tensor() * (1.0 - self.lr * self.weight_decay))? - (update * self.lr)?)?;
            var.set(&theta)?;
        }
        Ok(norm)
    }

    /// Moments as named tensors (`adam.m.NAME`, `adam.v.NAME`).
    pub fn state(&self) -> BTreeMap<String, Tensor> {
        let mut out = BTreeMap::new();
        for (name, _, m, v) in &self.vars {
            out.insert(format!("adam.m.{name}"), m.clone());
            out.insert(format!("adam.v.{name}"), v.clone());
        }
        out
    }

    /// Restores moments saved by [`Self::state`]; a missing or misshapen one is an error.
    pub fn restore(&mut self, state: &BTreeMap<String, Tensor>, step: u64) -> Result<()> {
        for (name, var, m, v) in self.vars.iter_mut() {
            for (key, slot) in [
                (format!("adam.m.{name}"), &mut *m),
                (format!("adam.v.{name}"), &mut *v),
            ] {
                let t = state
                    .get(&key)
                    .ok_or_else(|| candle_core::Error::Msg(format!("checkpoint lacks {key}")))?;
                if t.dims() != var.as_tensor().dims() {
                    candle_core::bail!(
                        "checkpoint {key} has shape {:?}, the parameter {:?}",
                        t.dims(),
                        var.as_tensor().dims()
                    );
                }
                *slot = t.clone();
            }
        }
        self.step = step;
        Ok(())
    }
}
