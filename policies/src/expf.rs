//! `expf` as glibc computes it, bit for bit, one at a time ([`exp`]) or
//! eight at a time in AVX2 ([`exp_in_place`]).
//!
//! Every tanh of the networks, the trainer's and the host's, is 2σ(2x) − 1,
//! and its `exp` was 7 % of a robust run's time (`perf`): libm's `expf` is a
//! scalar call, which keeps the loop around it scalar too. Written here
//! because no crate gives libm's bits: vector exps (sleef and the like) round
//! differently, and the weights of every committed run depend on these bits.
//!
//! The algorithm is glibc's (`sysdeps/ieee754/flt-32/e_expf.c`, by Szabolcs
//! Nagy, since glibc 2.27): in double precision, x·32/ln 2 = k + r, then
//! 2^(k/32) from a table of 32 and a cubic in r. The constants and the fused
//! multiply-adds are those of its FMA build (`__expf_fma`, which glibc picks
//! on CPUs with FMA), read from the machine's `libm.so.6`. [`exp`] uses
//! `f64::mul_add` for them, so it gives the same bits on every CPU, with FMA
//! or without; `f32::exp` does so only where libm picks `__expf_fma`.

/// 2^(i/32) for i in 0..32, each less i·2^47 in its bits (glibc's `__exp2f_data.tab`).
const TAB: [u64; 32] = [
    0x3ff0000000000000,
    0x3fefd9b0d3158574,
    0x3fefb5586cf9890f,
    0x3fef9301d0125b51,
    0x3fef72b83c7d517b,
    0x3fef54873168b9aa,
    0x3fef387a6e756238,
    0x3fef1e9df51fdee1,
    0x3fef06fe0a31b715,
    0x3feef1a7373aa9cb,
    0x3feedea64c123422,
    0x3feece086061892d,
    0x3feebfdad5362a27,
    0x3feeb42b569d4f82,
    0x3feeab07dd485429,
    0x3feea47eb03a5585,
    0x3feea09e667f3bcd,
    0x3fee9f75e8ec5f74,
    0x3feea11473eb0187,
    0x3feea589994cce13,
    0x3feeace5422aa0db,
    0x3feeb737b0cdc5e5,
    0x3feec49182a3f090,
    0x3feed503b23e255d,
    0x3feee89f995ad3ad,
    0x3feeff76f2fb5e47,
    0x3fef199bdd85529c,
    0x3fef3720dcef9069,
    0x3fef5818dcfba487,
    0x3fef7c97337b9b5f,
    0x3fefa4afa2a490da,
    0x3fefd0765b6e4540,
];
/// 32 / ln 2.
const INV_LN2_N: u64 = 0x40471547652b82fe;
/// 1.5 · 2^52: adding it rounds to an integer, ties to even.
const SHIFT: u64 = 0x4338000000000000;
/// The cubic's coefficients, scaled for r in units of ln 2 / 32.
const C: [u64; 3] = [0x3ebc6af84b912394, 0x3f2ebfce50fac4f3, 0x3f962e42ff0c52d6];

/// Bits 20..31 of |x| at and above which [`exp`] takes glibc's slow path
/// (|x| ≥ 88, infinities and NaN).
const SLOW_ABSTOP: u32 = 0x42b;

/// e^x, equal bit for bit to glibc's `expf` where it runs `__expf_fma`.
#[inline]
pub fn exp(x: f32) -> f32 {
    match (x.to_bits() >> 20) & 0x7ff >= SLOW_ABSTOP {
        true => exp_slow(x),
        false => exp_fast(x),
    }
}

/// glibc's fast path: x·32/ln 2 = k + r, then 2^(k/32) · (1 + r(C2 + r(C1 + r C0))).
#[inline(always)]
fn exp_fast(x: f32) -> f32 {
    exp_fast_with(x, |a, b, c, _| a.mul_add(b, c))
}

/// The fast path with its five multiply-adds, numbered in order, done by `fma`.
#[inline(always)]
fn exp_fast_with(x: f32, fma: impl Fn(f64, f64, f64, usize) -> f64) -> f32 {
    let f = f64::from_bits;
    let xd = x as f64;
    let kds = fma(f(INV_LN2_N), xd, f(SHIFT), 0);
    let ki = kds.to_bits();
    let kd = kds - f(SHIFT);
    let r = fma(f(INV_LN2_N), xd, -kd, 1);
    let s = f64::from_bits(TAB[(ki % 32) as usize].wrapping_add(ki << 47));
    let z = fma(f(C[0]), r, f(C[1]), 2);
    let y = fma(r, f(C[2]), 1.0, 3);
    (fma(z, r * r, y, 4) * s) as f32
}

/// The fast path (|x| < 88) with its multiply-add `k` (0..5, in order)
/// rounded twice, as a multiply then an add: how the tests and
/// `studies/expf_exhaustive` show that each fusion is glibc's.
pub fn exp_split(x: f32, k: usize) -> f32 {
    exp_fast_with(x, |a, b, c, i| match i == k {
        true => a * b + c,
        false => a.mul_add(b, c),
    })
}

/// glibc's slow path: |x| ≥ 88, infinities and NaN.
#[cold]
fn exp_slow(x: f32) -> f32 {
    let bits = x.to_bits();
    let square = |y: f32| y * y;
    if bits == f32::NEG_INFINITY.to_bits() {
        0.0
    } else if (bits >> 20) & 0x7ff > 0x7f7 {
        x + x
    } else if x > f32::from_bits(0x42b17217) {
        // Past log(2^128): overflow, as glibc's 2^97 · 2^97.
        square(f32::from_bits(0x70000000))
    } else if x < f32::from_bits(0xc2cff1b4) {
        // Below log(2^-150): underflow to 0, as 2^-95 · 2^-95.
        square(f32::from_bits(0x10000000))
    } else if x < f32::from_bits(0xc2ce8ecf) {
        // Below log(2^-149): the least subnormal, as (1.25 · 2^-75)².
        square(f32::from_bits(0x1a200000))
    } else {
        exp_fast(x)
    }
}

/// `xs[i] = e^xs[i]`, each equal to [`exp`]: eight at a time where the CPU
/// has AVX2 and FMA.
pub fn exp_in_place(xs: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has AVX2 and FMA, checked just above.
        unsafe { exp_in_place_avx2(xs) };
        return;
    }
    xs.iter_mut().for_each(|x| *x = exp(*x));
}

/// [`exp`]'s fast path on eight lanes, as two of four doubles; lanes on the
/// slow path are done again by [`exp`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn exp_in_place_avx2(xs: &mut [f32]) {
    use std::arch::x86_64::*;
    let f = |b: u64| _mm256_set1_pd(f64::from_bits(b));
    let (inv_ln2_n, shift, one) = (f(INV_LN2_N), f(SHIFT), _mm256_set1_pd(1.0));
    let (c0, c1, c2) = (f(C[0]), f(C[1]), f(C[2]));
    let four = |x: __m128| -> __m128 {
        let xd = _mm256_cvtps_pd(x);
        let kds = _mm256_fmadd_pd(inv_ln2_n, xd, shift);
        let ki = _mm256_castpd_si256(kds);
        let kd = _mm256_sub_pd(kds, shift);
        let r = _mm256_fmsub_pd(inv_ln2_n, xd, kd);
        let index = _mm256_and_si256(ki, _mm256_set1_epi64x(31));
        // SAFETY: every index is in 0..32, within TAB.
        let tab = unsafe { _mm256_i64gather_epi64::<8>(TAB.as_ptr() as *const i64, index) };
        let s = _mm256_castsi256_pd(_mm256_add_epi64(tab, _mm256_slli_epi64::<47>(ki)));
        let z = _mm256_fmadd_pd(c0, r, c1);
        let r2 = _mm256_mul_pd(r, r);
        let y = _mm256_fmadd_pd(r, c2, one);
        let y = _mm256_fmadd_pd(z, r2, y);
        _mm256_cvtpd_ps(_mm256_mul_pd(y, s))
    };
    let (abs_mask, slow) = (
        _mm256_set1_epi32(0x7fff_ffff),
        _mm256_set1_epi32(((SLOW_ABSTOP << 20) - 1) as i32),
    );
    let mut chunks = xs.chunks_exact_mut(8);
    for c in &mut chunks {
        // SAFETY: the chunk holds eight f32.
        let x = unsafe { _mm256_loadu_ps(c.as_ptr()) };
        let lo = four(_mm256_castps256_ps128(x));
        let hi = four(_mm256_extractf128_ps::<1>(x));
        let y = _mm256_insertf128_ps::<1>(_mm256_castps128_ps256(lo), hi);
        // Lanes with |x| at or past the slow path's bound, NaN among them.
        let abs = _mm256_and_si256(_mm256_castps_si256(x), abs_mask);
        let slow_lanes = _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpgt_epi32(abs, slow)));
        let mut out = [0f32; 8];
        // SAFETY: out has room for eight f32.
        unsafe { _mm256_storeu_ps(out.as_mut_ptr(), y) };
        for (l, (o, x)) in out.iter_mut().zip(c.iter()).enumerate() {
            if slow_lanes & (1 << l) != 0 {
                *o = exp(*x);
            }
        }
        c.copy_from_slice(&out);
    }
    chunks
        .into_remainder()
        .iter_mut()
        .for_each(|x| *x = exp(*x));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The only floats whose exp changes when multiply-add 1 is split, of all
    /// 2^32; splitting any other changes none
    /// (`cargo run --release -p studies --bin expf_exhaustive`).
    const FMA_1_SHOWS: [u32; 2] = [0x4202422f, 0xc27c65d9];

    #[test]
    fn the_samples_hold_the_inputs_that_show_the_fused_multiply_add() {
        for b in FMA_1_SHOWS {
            let x = f32::from_bits(b);
            assert_ne!(exp_split(x, 1).to_bits(), exp(x).to_bits(), "exp({x})");
        }
    }

    /// Float bit patterns spread over all of them, with the slow path's
    /// bounds and their neighbours, zeros and infinities.
    fn samples() -> Vec<f32> {
        let mut v: Vec<f32> = (0..=u32::MAX / 4099)
            .map(|k| f32::from_bits(k * 4099))
            .collect();
        for b in [
            0x42b17217u32,
            0xc2cff1b4,
            0xc2ce8ecf,
            0x42b00000,
            0xc2b00000,
        ] {
            for d in 0..3 {
                v.extend([f32::from_bits(b - d), f32::from_bits(b + d)]);
            }
        }
        v.extend((-4000..4000).map(|k| k as f32 * 0.0137));
        v.extend(FMA_1_SHOWS.map(f32::from_bits));
        v.extend([0.0, -0.0, f32::INFINITY, f32::NEG_INFINITY, f32::NAN]);
        v
    }

    #[test]
    fn exp_is_within_half_an_ulp_and_a_bit_of_the_true_exp() {
        for x in samples() {
            let y = exp(x);
            let want = (x as f64).exp();
            if x.is_nan() {
                assert!(y.is_nan());
            } else if want > f32::MAX as f64 {
                assert_eq!(y, f32::INFINITY, "exp({x})");
            } else if want >= f32::MIN_POSITIVE as f64 {
                let ulp = 2f64.powf(want.log2().floor() - 23.0);
                assert!(
                    (y as f64 - want).abs() <= 0.502 * ulp,
                    "exp({x}) = {y}, {want}"
                );
            } else {
                // Subnormal: within one least subnormal.
                assert!((y as f64 - want).abs() <= 1.5e-45, "exp({x}) = {y}, {want}");
            }
        }
    }

    #[test]
    fn exp_is_glibcs_expf_where_libm_runs_its_fma_build() {
        #[cfg(all(target_arch = "x86_64", target_os = "linux", target_env = "gnu"))]
        if std::arch::is_x86_feature_detected!("fma") {
            for x in samples() {
                assert_eq!(exp(x).to_bits(), x.exp().to_bits(), "exp({x})");
            }
        }
    }

    #[test]
    fn the_eight_lane_exp_gives_the_scalar_bits_in_every_lane() {
        let xs = samples();
        // Lengths that are not a multiple of eight leave a tail.
        for offset in [0, 3] {
            let mut ys = xs[offset..].to_vec();
            exp_in_place(&mut ys);
            for (x, y) in xs[offset..].iter().zip(&ys) {
                assert_eq!(y.to_bits(), exp(*x).to_bits(), "exp({x})");
            }
        }
    }
}
