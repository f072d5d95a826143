//! The host's networks: dense layers and the tanh MLP that act in the
//! trainer's rollouts, in evaluation and in the C export's reference, in f32
//! on the CPU, one observation at a time.
//!
//! Written by hand: `policies` runs a policy without the trainer's candle,
//! and a tanh layer is a few lines. The AVX path does the portable path's
//! multiplies and adds in the same order, so both give the same bits.

/// A dense layer: `y = W x + b`, W row-major (out × in).
#[derive(Debug, Clone, PartialEq)]
pub struct Dense {
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
    pub inputs: usize,
    pub outputs: usize,
}

/// A multilayer perceptron with tanh on every hidden layer.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    pub layers: Vec<Dense>,
}

/// Dot product in eight fixed lanes (vectorisable, and the same order every
/// time: [`dot_avx`] gives the same bits).
#[inline]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    let tail: f32 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7])) + tail
}

/// tanh of every element as 2σ(2x) − 1, as the trainer's candle networks
/// compute it: within 2e-7 of `f32::tanh` (`tests` below) and a third of its
/// cost, which was a tenth of a robust run's time (libm's `expm1f`, by
/// `perf`). The exps go eight at a time ([`crate::expf::exp_in_place`]).
pub fn tanh_in_place(xs: &mut [f32]) {
    xs.iter_mut().for_each(|x| *x *= -2.0);
    crate::expf::exp_in_place(xs);
    xs.iter_mut().for_each(|e| *e = 2.0 / (1.0 + *e) - 1.0);
}

impl Dense {
    /// Row `o` of the weight: output `o`'s weights.
    fn row(&self, o: usize) -> &[f32] {
        &self.weight[o * self.inputs..(o + 1) * self.inputs]
    }
}

impl Mlp {
    /// Forward pass of one input.
    pub fn forward(&self, x: &[f32]) -> Vec<f32> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX, checked just above.
            return unsafe { self.forward_avx(x) };
        }
        self.forward_portable(x)
    }

    /// The forward pass with [`dot_avx`]: the eight lanes of [`dot`] in one
    /// register, four rows at a time, the same operations in the same order
    /// (no FMA), so the same bits as [`Mlp::forward_portable`] (tested). The
    /// host's forward passes were 13 % of a robust run (`perf`), and the
    /// default x86-64 target has only SSE2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn forward_avx(&self, x: &[f32]) -> Vec<f32> {
        self.forward_with(x, |l, cur, next| {
            // Four rows at a time: four independent sums hide the adds' latency.
            let done = next.len() / 4 * 4;
            for (q, y) in next[..done].chunks_exact_mut(4).enumerate() {
                let o = 4 * q;
                let rows = [l.row(o), l.row(o + 1), l.row(o + 2), l.row(o + 3)];
                // SAFETY: this function runs only where the CPU has AVX.
                let d = unsafe { dot4_avx(rows, cur) };
                y.iter_mut().zip(d).for_each(|(y, d)| *y += d);
            }
            for (o, y) in next.iter_mut().enumerate().skip(done) {
                // SAFETY: as above.
                *y += unsafe { dot_avx(l.row(o), cur) };
            }
        })
    }

    fn forward_portable(&self, x: &[f32]) -> Vec<f32> {
        self.forward_with(x, |l, cur, next| {
            for (o, y) in next.iter_mut().enumerate() {
                *y += dot(l.row(o), cur);
            }
        })
    }

    /// The layers in turn: each output starts at its bias, `add_products`
    /// adds the weights' products with the input, then tanh on hidden layers.
    #[inline(always)]
    fn forward_with(
        &self,
        x: &[f32],
        add_products: impl Fn(&Dense, &[f32], &mut [f32]),
    ) -> Vec<f32> {
        let mut cur = x.to_vec();
        let last = self.layers.len() - 1;
        for (k, l) in self.layers.iter().enumerate() {
            let mut next = l.bias.clone();
            add_products(l, &cur, &mut next);
            if k < last {
                tanh_in_place(&mut next);
            }
            cur = next;
        }
        cur
    }
}

/// [`dot`] in one AVX register: lane `l` sums `a[8i + l] b[8i + l]` over `i`
/// in order, then the lanes and the tail as [`dot`] adds them.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn dot_avx(a: &[f32], b: &[f32]) -> f32 {
    use std::arch::x86_64::{
        _mm256_add_ps, _mm256_loadu_ps, _mm256_mul_ps, _mm256_setzero_ps, _mm256_storeu_ps,
    };
    let n = a.len().min(b.len());
    let mut acc = _mm256_setzero_ps();
    let mut i = 0;
    while i + 8 <= n {
        // SAFETY: i + 8 <= n, within both slices.
        let (x, y) = unsafe {
            (
                _mm256_loadu_ps(a.as_ptr().add(i)),
                _mm256_loadu_ps(b.as_ptr().add(i)),
            )
        };
        acc = _mm256_add_ps(acc, _mm256_mul_ps(x, y));
        i += 8;
    }
    let mut l = [0f32; 8];
    // SAFETY: l has room for eight lanes.
    unsafe { _mm256_storeu_ps(l.as_mut_ptr(), acc) };
    let tail: f32 = a[i..n].iter().zip(&b[i..n]).map(|(x, y)| x * y).sum();
    ((l[0] + l[1]) + (l[2] + l[3])) + ((l[4] + l[5]) + (l[6] + l[7])) + tail
}

/// [`dot_avx`] of four rows with one input, each row's sum in its own
/// register, in [`dot`]'s order.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn dot4_avx(rows: [&[f32]; 4], x: &[f32]) -> [f32; 4] {
    use std::arch::x86_64::{
        _mm256_add_ps, _mm256_loadu_ps, _mm256_mul_ps, _mm256_setzero_ps, _mm256_storeu_ps,
    };
    let n = x.len();
    assert!(
        rows.iter().all(|r| r.len() == n),
        "rows as long as the input"
    );
    let mut acc = [_mm256_setzero_ps(); 4];
    let mut i = 0;
    while i + 8 <= n {
        // SAFETY: i + 8 <= n, within the input and every row.
        let xv = unsafe { _mm256_loadu_ps(x.as_ptr().add(i)) };
        for (a, r) in acc.iter_mut().zip(rows) {
            // SAFETY: as above.
            let w = unsafe { _mm256_loadu_ps(r.as_ptr().add(i)) };
            *a = _mm256_add_ps(*a, _mm256_mul_ps(w, xv));
        }
        i += 8;
    }
    let mut out = [0f32; 4];
    for ((o, a), r) in out.iter_mut().zip(acc).zip(rows) {
        let mut l = [0f32; 8];
        // SAFETY: l has room for eight lanes.
        unsafe { _mm256_storeu_ps(l.as_mut_ptr(), a) };
        let tail: f32 = r[i..n].iter().zip(&x[i..n]).map(|(w, x)| w * x).sum();
        *o = ((l[0] + l[1]) + (l[2] + l[3])) + ((l[4] + l[5]) + (l[6] + l[7])) + tail;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX forward pass is the portable one to the last bit, on widths
    /// with and without a remainder after the eight lanes.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx_forward_pass_gives_the_portable_bits() {
        if !std::arch::is_x86_feature_detected!("avx") {
            return;
        }
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut dense = |i: usize, o: usize| Dense {
            weight: (0..i * o).map(|_| rng.random_range(-0.3..0.3)).collect(),
            bias: (0..o).map(|_| rng.random_range(-0.1..0.1)).collect(),
            inputs: i,
            outputs: o,
        };
        let net = Mlp {
            layers: vec![dense(27, 128), dense(128, 128), dense(128, 5)],
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        for _ in 0..200 {
            let x: Vec<f32> = (0..27).map(|_| rng.random_range(-3.0..3.0)).collect();
            let fast = unsafe { net.forward_avx(&x) };
            let plain = net.forward_portable(&x);
            let bits = |v: &[f32]| v.iter().map(|y| y.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&fast), bits(&plain));
        }
    }

    #[test]
    fn the_fast_tanh_is_tanh() {
        let mut worst = 0f32;
        let xs: Vec<f32> = (-100_000..=100_000).map(|k| k as f32 * 1e-4).collect();
        let mut ys = xs.clone();
        tanh_in_place(&mut ys);
        for (x, y) in xs.iter().zip(&ys) {
            worst = worst.max((y - x.tanh()).abs());
        }
        assert!(worst <= 2e-7, "{worst:e}");
        let mut ends = [-60.0, 60.0];
        tanh_in_place(&mut ends);
        assert_eq!(ends, [-1.0, 1.0]);
    }
}
