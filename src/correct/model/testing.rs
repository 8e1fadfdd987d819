//! Test helpers shared by the network's blocks: tensor differences and the check of autograd
//! against central finite differences.
use candle_core::{Device, Tensor, Var};

/// max |a − b| over all entries.
pub fn max_abs_diff(a: &Tensor, b: &Tensor) -> f64 {
    (a - b)
        .and_then(|d| d.abs())
        .and_then(|d| d.flatten_all())
        .and_then(|d| d.to_dtype(candle_core::DType::F64))
        .and_then(|d| d.max(0))
        .and_then(|d| d.to_scalar::<f64>())
        .expect("same shapes")
}

/// Checks every `step`-th entry of each of `vars` (f64): the gradient of `loss` by autograd
/// against `(loss(v + ε) − loss(v − ε)) / 2ε`, within `tol · (1 + |fd|)`.
pub fn check_gradients(
    vars: &[&Var],
    names: &[&str],
    step: usize,
    tol: f64,
    loss: impl Fn(&[Tensor]) -> Tensor,
) {
    let args: Vec<Tensor> = vars.iter().map(|v| v.as_tensor().clone()).collect();
    let grads = loss(&args).backward().expect("backward");
    for (vi, var) in vars.iter().enumerate() {
        let g: Vec<f64> = grads
            .get(var)
            .expect("a gradient")
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        let base: Vec<f64> = var.as_tensor().flatten_all().unwrap().to_vec1().unwrap();
        let shape = var.as_tensor().shape().clone();
        let mut checked = 0;
        for i in (0..base.len()).step_by(step) {
            let eps = 1e-6;
            let at = |delta: f64| -> f64 {
                let mut v = base.clone();
                v[i] += delta;
                let mut a = args.clone();
                a[vi] = Tensor::from_vec(v, shape.clone(), &Device::Cpu).unwrap();
                loss(&a).to_scalar::<f64>().unwrap()
            };
            let fd = (at(eps) - at(-eps)) / (2.0 * eps);
            assert!(
                (fd - g[i]).abs() <= tol * (1.0 + fd.abs()),
                "{}[{i}]: autograd {} vs finite difference {fd}",
                names[vi],
                g[i]
            );
            checked += 1;
        }
        assert!(checked >= 3, "{}: too few entries checked", names[vi]);
    }
}
