//! The network pieces PPO needs, beside the algorithm: running
//! normalisation, orthogonal init, the two MLPs as candle variables, Adam,
//! and the gradient helpers (a loss's gradients, their sum and clip, the
//! minibatch shuffle).
//!
//! Written here rather than taken from candle-nn, each for a measured reason:
//! * Adam runs on the host over flat slices, with moments we own (candle-nn's
//!   are private, so they could not be checkpointed), and at these sizes a
//!   dozen candle ops per parameter cost more than the arithmetic;
//! * tanh is 2σ(2x) − 1, equal to 1e-7 and 3.5–4× faster than candle's, and
//!   each layer (matrix product, bias and tanh) is one op (`Layer`), not a
//!   dozen, calling the `gemm` kernel candle's own matmul calls;
//! * orthogonal init (CleanRL's `layer_init`) is not in candle-nn;
//! * [`RunningMeanStd`] is Gymnasium's normalisation wrappers' statistic.

use anyhow::Result;
use candle_core::{CpuStorage, CustomOp3, Device, Layout, Shape, Tensor, Var};
use cat_env::ACT_DIM;
use cat_policies::checkpoint::NamedTensors;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Running mean and variance (Chan et al.), as Gymnasium's normalisation wrappers keep them.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RunningMeanStd {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    pub count: f64,
}

impl RunningMeanStd {
    pub fn new(n: usize) -> Self {
        RunningMeanStd {
            mean: vec![0.0; n],
            var: vec![1.0; n],
            count: 1e-4,
        }
    }
    /// Update with a batch of rows of width `mean.len()`.
    pub fn update(&mut self, batch: &[f32]) {
        let n = self.mean.len();
        let rows = batch.len() / n;
        if rows == 0 {
            return;
        }
        for i in 0..n {
            let col = (0..rows).map(|r| batch[r * n + i] as f64);
            let bm = col.clone().sum::<f64>() / rows as f64;
            let bv = col.map(|x| (x - bm) * (x - bm)).sum::<f64>() / rows as f64;
            let tot = self.count + rows as f64;
            let delta = bm - self.mean[i];
            let m2 = self.var[i] * self.count
                + bv * rows as f64
                + delta * delta * self.count * rows as f64 / tot;
            self.mean[i] += delta * rows as f64 / tot;
            self.var[i] = m2 / tot;
        }
        self.count += rows as f64;
    }
}

/// The networks as candle variables, in one fixed (sorted by name) order:
/// the order of the gradient norm's sum and of Adam's moments.
pub struct Net {
    pub names: Vec<String>,
    pub vars: Vec<Var>,
    /// Indices into `vars` of each layer's (weight, bias), input layer first.
    actor: [(usize, usize); 3],
    critic: [(usize, usize); 3],
    log_std: usize,
}

/// Orthogonal matrix (rows × cols) scaled by `gain`, from a seeded Gaussian (QR).
pub fn orthogonal(rows: usize, cols: usize, gain: f64, rng: &mut ChaCha8Rng) -> Vec<f32> {
    use cat_env::nalgebra::DMatrix;
    let (r, c) = (rows.max(cols), rows.min(cols));
    let a = DMatrix::<f64>::from_fn(r, c, |_, _| StandardNormal.sample(rng));
    let qr = a.qr();
    let (mut q, rr) = (qr.q(), qr.r());
    for j in 0..c {
        if rr[(j, j)] < 0.0 {
            q.column_mut(j).neg_mut();
        }
    }
    let m = if rows >= cols { q } else { q.transpose() };
    (0..rows)
        .flat_map(|i| (0..cols).map(move |j| (i, j)))
        .map(|(i, j)| (gain * m[(i, j)]) as f32)
        .collect()
}

impl Net {
    /// Fresh networks of `inputs` inputs and `hidden`-wide hidden layers (the
    /// actor's, the critic's): orthogonal weights (gain √2 hidden, 0.01 actor
    /// head, 1 critic head), zero biases.
    pub fn new(
        inputs: [usize; 2],
        hidden: [usize; 2],
        init_log_std: f64,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self> {
        let mut t: NamedTensors = NamedTensors::new();
        let heads = [
            ("actor", inputs[0], hidden[0], ACT_DIM, 0.01),
            ("critic", inputs[1], hidden[1], 1, 1.0),
        ];
        for (prefix, n_in, h, out, head_gain) in heads {
            let dims = [
                (n_in, h, 2f64.sqrt()),
                (h, h, 2f64.sqrt()),
                (h, out, head_gain),
            ];
            for (k, (i, o, g)) in dims.into_iter().enumerate() {
                t.insert(
                    format!("{prefix}.{k}.weight"),
                    (vec![o, i], orthogonal(o, i, g, rng)),
                );
                t.insert(format!("{prefix}.{k}.bias"), (vec![o], vec![0.0; o]));
            }
        }
        t.insert(
            "actor.log_std".into(),
            (vec![ACT_DIM], vec![init_log_std as f32; ACT_DIM]),
        );
        Self::from_tensors(&t)
    }

    /// The networks of these named tensors (the layout of `policy.safetensors`).
    pub fn from_tensors(t: &NamedTensors) -> Result<Self> {
        let mut names = Vec::new();
        let mut vars = Vec::new();
        for (name, (shape, data)) in t {
            names.push(name.clone());
            vars.push(Var::from_tensor(&Tensor::from_vec(
                data.clone(),
                shape.as_slice(),
                &Device::Cpu,
            )?)?);
        }
        let index = |name: &str| {
            names
                .binary_search_by(|n: &String| n.as_str().cmp(name))
                .map_err(|_| anyhow::anyhow!("the network has no parameter `{name}`"))
        };
        let layers = |prefix: &str| -> Result<[(usize, usize); 3]> {
            let layer = |k: usize| -> Result<(usize, usize)> {
                Ok((
                    index(&format!("{prefix}.{k}.weight"))?,
                    index(&format!("{prefix}.{k}.bias"))?,
                ))
            };
            Ok([layer(0)?, layer(1)?, layer(2)?])
        };
        let (actor, critic, log_std) =
            (layers("actor")?, layers("critic")?, index("actor.log_std")?);
        Ok(Net {
            names,
            vars,
            actor,
            critic,
            log_std,
        })
    }

    /// tanh as 2σ(2x) − 1: equal to 1e-7 and 3.5–4× faster than candle's scalar tanh.
    pub fn tanh(x: &Tensor) -> Result<Tensor> {
        Ok(candle_nn::ops::sigmoid(&x.affine(2.0, 0.0)?)?.affine(2.0, -1.0)?)
    }

    /// A 3-layer MLP, tanh between the layers, each layer one [`Layer`] op.
    fn mlp(&self, layers: &[(usize, usize); 3], x: &Tensor) -> Result<Tensor> {
        let mut h = x.clone();
        for (k, &(w, b)) in layers.iter().enumerate() {
            let (w, b) = (self.vars[w].as_tensor(), self.vars[b].as_tensor());
            h = h.apply_op3(w, b, Layer::new(k < 2, k > 0))?;
        }
        Ok(h)
    }

    /// The actor's mean action for a batch of its normalised inputs (rows × inputs).
    pub fn actor_mean(&self, obs: &Tensor) -> Result<Tensor> {
        self.mlp(&self.actor, obs)
    }

    /// The critic's value for a batch of normalised observations (rows × 1).
    pub fn value(&self, obs: &Tensor) -> Result<Tensor> {
        self.mlp(&self.critic, obs)
    }

    /// Whether every weight is finite.
    pub fn is_finite(&self) -> Result<bool> {
        for v in &self.vars {
            let t = v.as_tensor().flatten_all()?.to_vec1::<f32>()?;
            if !t.iter().all(|x| x.is_finite()) {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// The Gaussian's log-std, one per action element.
    pub fn log_std(&self) -> &Tensor {
        self.vars[self.log_std].as_tensor()
    }

    /// Named f32 tensors (the layout of `policy.safetensors`).
    pub fn tensors(&self) -> Result<NamedTensors> {
        let mut t = NamedTensors::new();
        for (n, v) in self.names.iter().zip(&self.vars) {
            let x = v.as_tensor();
            t.insert(
                n.clone(),
                (x.dims().to_vec(), x.flatten_all()?.to_vec1::<f32>()?),
            );
        }
        Ok(t)
    }
}

/// A whole layer as one candle op: `y = act(x Wᵀ + b)`, with the bias `b`
/// added to every row and `act` the tanh as 2σ(2z) − 1 ([`Net::tanh`]) or
/// none (the heads).
///
/// The same arithmetic, in the same order, as the chain of candle ops it
/// replaces (`x.matmul(&w.t())`, `+ 1·bᵀ`, `affine`, `sigmoid`, `affine`,
/// and their backward passes with their gradient sums from zero), so the
/// weights stay the same bit for bit (`fused_layer_is_the_op_chain_bit_for_bit`):
/// the product is the `gemm` call candle's CPU matmul makes, with the same
/// strides. What the chain spent besides the arithmetic goes: its dozen ops
/// a layer, each with its buffer, their zeroed gradient sums, and, on the
/// input layer (`input_grad: false`), the gradient of the minibatch itself,
/// a matrix product whose result nothing read.
struct Layer {
    tanh: bool,
    /// Whether the backward pass returns the gradient of the input `x`
    /// (false on the input layer: `x` is the data).
    input_grad: bool,
    /// σ(2z) of the forward pass, row-major, kept for the backward pass.
    sigma: std::sync::Mutex<Vec<f32>>,
}

impl Layer {
    fn new(tanh: bool, input_grad: bool) -> Self {
        Layer {
            tanh,
            input_grad,
            sigma: std::sync::Mutex::new(Vec::new()),
        }
    }
}

/// A contiguous f32 slice of a storage, or an error naming the op.
fn f32_slice<'a>(s: &'a CpuStorage, l: &Layout) -> candle_core::Result<&'a [f32]> {
    match (s, l.contiguous_offsets()) {
        (CpuStorage::F32(v), Some((a, b))) => Ok(&v[a..b]),
        _ => candle_core::bail!("layer takes contiguous f32 tensors"),
    }
}

impl CustomOp3 for Layer {
    fn name(&self) -> &'static str {
        "layer"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (x, w, b) = (f32_slice(s1, l1)?, f32_slice(s2, l2)?, f32_slice(s3, l3)?);
        let (rows, n_in) = l1.shape().dims2()?;
        let (n_out, w_in) = l2.shape().dims2()?;
        if w_in != n_in || b.len() != n_out {
            candle_core::bail!(
                "layer: input {rows}×{n_in}, weight {n_out}×{w_in}, bias {}",
                b.len()
            );
        }
        // z = x Wᵀ as candle's matmul computes `x.matmul(&w.t())`: x row-major,
        // Wᵀ as W's transposed view (column stride n_in, row stride 1).
        let mut y = product(rows, n_out, n_in, (x, 1, n_in), (w, n_in, 1));
        for row in y.chunks_exact_mut(n_out) {
            row.iter_mut().zip(b).for_each(|(z, b)| *z += b);
        }
        if self.tanh {
            // affine(2, 0), sigmoid, affine(2, −1), as candle computes them,
            // with candle's `f32::exp` as glibc's, eight at a time.
            let mut sigma: Vec<f32> = y.iter().map(|z| -(z * 2.0 + 0.0)).collect();
            cat_policies::expf::exp_in_place(&mut sigma);
            for (y, s) in y.iter_mut().zip(sigma.iter_mut()) {
                *s = (*s + 1.0).recip();
                *y = *s * 2.0 + -1.0;
            }
            *self.sigma.lock().expect("not poisoned") = sigma;
        }
        Ok((CpuStorage::F32(y), Shape::from((rows, n_out))))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        b: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (rows, n_in) = x.dims2()?;
        let n_out = w.dims2()?.0;
        // z's gradient, summed from zero as candle's gradient store sums it.
        let gz: Vec<f32> = on_host(grad, |g| match self.tanh {
            false => g.iter().map(|g| 0.0 + g).collect(),
            true => {
                let sigma = self.sigma.lock().expect("not poisoned");
                // Each backward step with its sum from zero, as candle's:
                // affine(2, −1), then sigmoid's g·((1 − σ)σ), then affine(2, 0).
                g.iter()
                    .zip(sigma.iter())
                    .map(|(g, s)| {
                        let g_sigma = 0.0 + (g * 2.0 + 0.0);
                        let g_2z = 0.0 + g_sigma * ((1.0 - s) * s);
                        0.0 + (0.0 + (g_2z * 2.0 + 0.0))
                    })
                    .collect()
            }
        })?;
        let dz = (gz.as_slice(), 1, n_out);
        // The matmul's backward as candle computes it: x's gradient
        // `grad_z · (Wᵀ)ᵀ`, and Wᵀ's `xᵀ · grad_z`, which the transpose hands
        // back to W; the bias's as `1ᵀ · grad_z`, a product with a column of
        // ones as when the bias entered as `1·bᵀ` (candle's strided row sum was slower).
        let grad_x = match self.input_grad {
            true => Some(on_host(w, |w| {
                product(rows, n_in, n_out, dz, (w, 1, n_in))
            })?),
            false => None,
        };
        let grad_wt = on_host(x, |x| product(n_in, n_out, rows, (x, n_in, 1), dz))?;
        let grad_b = product(1, n_out, rows, (&vec![1.0; rows], 1, 1), dz);
        let dev = x.device();
        Ok((
            grad_x
                .map(|g| Tensor::from_vec(g, (rows, n_in), dev))
                .transpose()?,
            Some(Tensor::from_vec(grad_wt, (n_in, n_out), dev)?.t()?),
            Some(Tensor::from_vec(grad_b, b.dims(), dev)?),
        ))
    }
}

/// `f` of a contiguous f32 tensor's elements, read where they lie.
fn on_host<R>(t: &Tensor, f: impl FnOnce(&[f32]) -> R) -> candle_core::Result<R> {
    let (storage, layout) = t.storage_and_layout();
    match &*storage {
        candle_core::Storage::Cpu(s) => Ok(f(f32_slice(s, layout)?)),
        _ => candle_core::bail!("layer runs on the CPU"),
    }
}

/// `lhs · rhs`, m × k by k × n, into a new row-major m × n buffer: the
/// `gemm` call candle's CPU matmul makes, with the same strides, on this
/// thread (the shards are the parallelism). Each operand is its elements
/// with their column and row strides.
fn product(
    m: usize,
    n: usize,
    k: usize,
    lhs: (&[f32], usize, usize),
    rhs: (&[f32], usize, usize),
) -> Vec<f32> {
    let last = |(v, cs, rs): (&[f32], usize, usize), rows: usize, cols: usize| {
        assert!(
            (rows - 1) * rs + (cols - 1) * cs < v.len(),
            "operand too short"
        );
    };
    assert!(m > 0 && n > 0 && k > 0, "an empty product");
    last(lhs, m, k);
    last(rhs, k, n);
    let mut dst: Vec<f32> = Vec::with_capacity(m * n);
    // SAFETY: the operands hold every element their strides reach (checked
    // above), and the destination has room for m × n. With `read_dst` false
    // gemm writes every destination element without reading it (α is zeroed
    // and β = 1 scales the product), so all m × n are set when it returns.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            false,
            lhs.0.as_ptr(),
            lhs.1 as isize,
            lhs.2 as isize,
            rhs.0.as_ptr(),
            rhs.1 as isize,
            rhs.2 as isize,
            0.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
        dst.set_len(m * n);
    }
    dst
}

/// Adam whose moments we own (candle-nn's are private), so they can be
/// checkpointed. It runs on the host, over flat f32 slices: at these sizes a
/// dozen candle ops per parameter tensor cost more than the arithmetic.
pub struct Adam {
    /// First and second moments, one flat vector per parameter (the net's order).
    pub m: Vec<Vec<f32>>,
    pub v: Vec<Vec<f32>>,
    pub step: u64,
    pub eps: f64,
}

impl Adam {
    const BETA1: f64 = 0.9;
    const BETA2: f64 = 0.999;

    pub fn new(net: &Net, eps: f64) -> Self {
        let zeros: Vec<Vec<f32>> = net
            .vars
            .iter()
            .map(|v| vec![0.0; v.as_tensor().elem_count()])
            .collect();
        Adam {
            m: zeros.clone(),
            v: zeros,
            step: 0,
            eps,
        }
    }

    /// One step with gradients `grads` (flat, already clipped), learning rate `lr`.
    pub fn step(&mut self, net: &Net, grads: &[Vec<f32>], lr: f64) -> Result<()> {
        self.step += 1;
        let (b1, b2) = (Self::BETA1 as f32, Self::BETA2 as f32);
        let bc1 = (1.0 - Self::BETA1.powi(self.step as i32)) as f32;
        let bc2 = (1.0 - Self::BETA2.powi(self.step as i32)) as f32;
        let (eps, lr) = (self.eps as f32, lr as f32);
        for (i, (var, g)) in net.vars.iter().zip(grads).enumerate() {
            let x = var.as_tensor();
            let mut w = x.flatten_all()?.to_vec1::<f32>()?;
            anyhow::ensure!(
                self.m[i].len() == w.len() && g.len() == w.len(),
                "{}: {} weights, {} gradients, {} moments",
                net.names[i],
                w.len(),
                g.len(),
                self.m[i].len()
            );
            // Zipped, not indexed: no bounds checks, so the loop vectorises;
            // each element's arithmetic is the same, in the same order.
            let state = self.m[i].iter_mut().zip(self.v[i].iter_mut());
            for ((w, g), (m, v)) in w.iter_mut().zip(g).zip(state) {
                *m = b1 * *m + (1.0 - b1) * g;
                *v = b2 * *v + (1.0 - b2) * g * g;
                *w -= lr * (*m / bc1) / ((*v / bc2).sqrt() + eps);
            }
            var.set(&Tensor::from_vec(w, x.dims(), &Device::Cpu)?)?;
        }
        Ok(())
    }
}

// The gradient helpers PPO and the demonstrations' clone share.

/// Fisher-Yates with our own RNG: the same order for a seed on any platform.
pub fn shuffle<T>(v: &mut [T], rng: &mut ChaCha8Rng) {
    for i in (1..v.len()).rev() {
        v.swap(i, rng.random_range(0..=i));
    }
}

/// `grads += other`, parameter by parameter (both flat, in the net's order).
pub fn add_gradients(grads: &mut [Vec<f32>], other: &[Vec<f32>]) {
    for (g, h) in grads.iter_mut().zip(other) {
        g.iter_mut().zip(h).for_each(|(g, h)| *g += h);
    }
}

/// The loss's gradient for every parameter, flat, in the net's order.
pub fn gradients(net: &Net, loss: &Tensor) -> Result<Vec<Vec<f32>>> {
    let grads = loss.backward()?;
    let flat = net.vars.iter().map(|v| match grads.get(v.as_tensor()) {
        Some(g) => g.flatten_all()?.to_vec1::<f32>(),
        None => Ok(vec![0.0; v.as_tensor().elem_count()]),
    });
    Ok(flat.collect::<candle_core::Result<_>>()?)
}

/// Scale `grads` down to a global L2 norm of `max_norm` if it is larger.
pub fn clip_global_norm(grads: &mut [Vec<f32>], max_norm: f64) {
    let sq = grads.iter().flatten().map(|g| (*g as f64) * (*g as f64));
    let norm = sq.sum::<f64>().sqrt();
    if norm > max_norm {
        let k = (max_norm / (norm + 1e-6)) as f32;
        grads.iter_mut().flatten().for_each(|g| *g *= k);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn gradients_past_the_bound_are_scaled_to_it_and_others_left_alone() {
        let mut g = vec![vec![3.0f32, 0.0], vec![4.0]];
        clip_global_norm(&mut g, 1.0);
        let norm = g.iter().flatten().map(|x| x * x).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-5, "{norm}");
        assert!((g[0][0] / g[1][0] - 0.75).abs() < 1e-6);
        let mut small = vec![vec![0.3f32, 0.4]];
        clip_global_norm(&mut small, 1.0);
        assert_eq!(small, vec![vec![0.3, 0.4]]);
    }

    #[test]
    fn running_mean_std_equals_the_two_pass_statistics_of_all_it_saw() {
        let rows: Vec<f32> = (0..60)
            .map(|k| ((k * 37 % 11) as f32 - 4.0) * 0.7)
            .collect();
        let mut rms = RunningMeanStd::new(3);
        for batch in rows.chunks(3 * 4) {
            rms.update(batch);
        }
        for i in 0..3 {
            let col: Vec<f64> = rows.iter().skip(i).step_by(3).map(|x| *x as f64).collect();
            let n = col.len() as f64;
            let mean = col.iter().sum::<f64>() / n;
            let var = col.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
            // The prior (count 1e-4 at mean 0, var 1) weighs 1e-4 / 20.
            assert!(
                (rms.mean[i] - mean).abs() < 1e-4,
                "{} vs {mean}",
                rms.mean[i]
            );
            assert!(
                (rms.var[i] - var).abs() < 1e-4 * (1.0 + var),
                "{} vs {var}",
                rms.var[i]
            );
        }
        assert!((rms.count - (20.0 + 1e-4)).abs() < 1e-9);
    }

    #[test]
    fn adam_takes_the_steps_worked_by_hand() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let net = Net::new([cat_env::OBS_DIM; 2], [2, 2], -1.0, &mut rng).unwrap();
        let mut adam = Adam::new(&net, 1e-5);
        let w0 = net.tensors().unwrap();
        let lr = 0.01;
        let grads_of = |g: f32| -> Vec<Vec<f32>> {
            net.vars
                .iter()
                .map(|v| vec![g; v.as_tensor().elem_count()])
                .collect()
        };
        let (g1, g2) = (0.5f64, -2.0f64);
        adam.step(&net, &grads_of(g1 as f32), lr).unwrap();
        adam.step(&net, &grads_of(g2 as f32), lr).unwrap();
        // By hand: m_t = β1 m + (1 − β1) g, v_t = β2 v + (1 − β2) g², and
        // w −= lr m̂ / (√v̂ + ε) with the bias corrections 1 − β^t.
        let (b1, b2, eps) = (0.9f64, 0.999f64, 1e-5);
        let (m1, v1) = ((1.0 - b1) * g1, (1.0 - b2) * g1 * g1);
        let d1 = lr * (m1 / (1.0 - b1)) / ((v1 / (1.0 - b2)).sqrt() + eps);
        let (m2, v2) = (b1 * m1 + (1.0 - b1) * g2, b2 * v1 + (1.0 - b2) * g2 * g2);
        let d2 = lr * (m2 / (1.0 - b1 * b1)) / ((v2 / (1.0 - b2 * b2)).sqrt() + eps);
        let w2 = net.tensors().unwrap();
        for (name, (_, before)) in &w0 {
            let after = &w2[name].1;
            for (a, b) in after.iter().zip(before) {
                let want = *b as f64 - d1 - d2;
                assert!((*a as f64 - want).abs() < 1e-6, "{name}: {a} vs {want}");
            }
        }
        assert_eq!(adam.step, 2);
    }

    /// The layer as the chain of candle ops that [`Layer`] replaces.
    fn chain_layer(h: &Tensor, w: &Tensor, b: &Tensor, tanh: bool) -> Tensor {
        let ones = Tensor::ones((h.dims()[0], 1), h.dtype(), h.device()).unwrap();
        let z = (h.matmul(&w.t().unwrap()).unwrap()
            + ones.matmul(&b.unsqueeze(0).unwrap()).unwrap())
        .unwrap();
        match tanh {
            true => Net::tanh(&z).unwrap(),
            false => z,
        }
    }

    #[test]
    fn fused_layer_is_the_op_chain_bit_for_bit() {
        // A small net, and the robust recipe's sizes: a shard of 512 rows of
        // the actor's 24 inputs, 128 wide, into the 5 actions.
        fused_net_is_the_op_chain_bit_for_bit(300, 9, 16, 3);
        fused_net_is_the_op_chain_bit_for_bit(512, 24, 128, 5);
    }

    fn fused_net_is_the_op_chain_bit_for_bit(rows: usize, n_in: usize, hidden: usize, out: usize) {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let gauss = |n: usize, scale: f32, rng: &mut ChaCha8Rng| -> Vec<f32> {
            (0..n)
                .map(|_| scale * Distribution::<f32>::sample(&StandardNormal, rng))
                .collect::<Vec<f32>>()
        };
        let var = |shape: &[usize], scale: f32, rng: &mut ChaCha8Rng| {
            let n = shape.iter().product();
            Var::from_tensor(&Tensor::from_vec(gauss(n, scale, rng), shape, &Device::Cpu).unwrap())
                .unwrap()
        };
        // Wide weights drive some units into saturation, where σ's rounding shows.
        let w = [
            var(&[hidden, n_in], 3.0, &mut rng),
            var(&[hidden, hidden], 0.5, &mut rng),
            var(&[out, hidden], 0.5, &mut rng),
        ];
        let b = [
            var(&[hidden], 1.0, &mut rng),
            var(&[hidden], 1.0, &mut rng),
            var(&[out], 1.0, &mut rng),
        ];
        // The rows of a shard: a view into its minibatch, past an offset.
        let x = Tensor::from_vec(
            gauss((rows + 7) * n_in, 1.0, &mut rng),
            (rows + 7, n_in),
            &Device::Cpu,
        )
        .unwrap()
        .narrow(0, 7, rows)
        .unwrap();
        let target =
            Tensor::from_vec(gauss(rows * out, 1.0, &mut rng), (rows, out), &Device::Cpu).unwrap();
        let run = |fused: bool| -> (Vec<f32>, Vec<Vec<f32>>) {
            let mut h = x.clone();
            for k in 0..3 {
                let (w, b) = (w[k].as_tensor(), b[k].as_tensor());
                h = match fused {
                    true => h.apply_op3(w, b, Layer::new(k < 2, k > 0)).unwrap(),
                    false => chain_layer(&h, w, b, k < 2),
                };
            }
            let loss = (&h - &target).unwrap().sqr().unwrap().mean_all().unwrap();
            let grads = loss.backward().unwrap();
            let flat = w
                .iter()
                .chain(&b)
                .map(|v| {
                    let g = grads.get(v.as_tensor()).expect("a gradient for every var");
                    g.flatten_all().unwrap().to_vec1::<f32>().unwrap()
                })
                .collect();
            (h.flatten_all().unwrap().to_vec1::<f32>().unwrap(), flat)
        };
        let (y_chain, g_chain) = run(false);
        let (y_fused, g_fused) = run(true);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<u32>>();
        assert_eq!(bits(&y_fused), bits(&y_chain), "forward");
        for (k, (f, c)) in g_fused.iter().zip(&g_chain).enumerate() {
            assert!(c.iter().any(|g| *g != 0.0), "parameter {k} has a gradient");
            assert_eq!(bits(f), bits(c), "gradient of parameter {k}");
        }
    }

    #[test]
    fn the_sigmoid_tanh_is_tanh_and_the_init_is_orthogonal() {
        let x: Vec<f32> = (-40..=40).map(|k| k as f32 * 0.2).collect();
        let t = Tensor::from_vec(x.clone(), x.len(), &Device::Cpu).unwrap();
        let y = Net::tanh(&t).unwrap().to_vec1::<f32>().unwrap();
        for (a, b) in x.iter().zip(y) {
            assert!((a.tanh() - b).abs() < 2e-7, "tanh({a}) = {b}");
        }
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (rows, cols, gain) = (4, 7, 2.0);
        let w = orthogonal(rows, cols, gain, &mut rng);
        // Rows orthonormal, times the gain.
        for i in 0..rows {
            for k in 0..rows {
                let dot: f32 = (0..cols).map(|j| w[i * cols + j] * w[k * cols + j]).sum();
                let want = if i == k { (gain * gain) as f32 } else { 0.0 };
                assert!((dot - want).abs() < 1e-5, "({i}, {k}): {dot}");
            }
        }
    }
}
