//! Every one of the 2^32 floats through `cat_policies::expf`: against libm's
//! `expf`, and the eight-lane path against the scalar one. Then, for each of
//! the five fused multiply-adds, the inputs whose bits change when it is
//! split into a multiply and an add: random inputs almost never show it (the
//! double result has 29 bits to spare before it is rounded), so the unit
//! tests take these inputs from here.
//!
//! `cargo run --release -p studies --bin expf_exhaustive` (about a minute on 2 cores)

use cat_policies::expf::{exp, exp_in_place, exp_split};
use rayon::prelude::*;

#[derive(Default)]
struct Tally {
    libm_differs: u64,
    lanes_differ: u64,
    /// Per split multiply-add: how many inputs change, and the first few.
    split: [(u64, Vec<u32>); 5],
}

fn main() {
    const BLOCK: u32 = 1 << 16;
    let t0 = std::time::Instant::now();
    let tally = (0..(1u64 << 32) / BLOCK as u64)
        .into_par_iter()
        .fold(Tally::default, |mut t, b| {
            let start = b as u32 * BLOCK;
            let xs: Vec<f32> = (start..=start + (BLOCK - 1)).map(f32::from_bits).collect();
            let mut lanes = xs.clone();
            exp_in_place(&mut lanes);
            for (x, lane) in xs.iter().zip(&lanes) {
                let y = exp(*x).to_bits();
                t.libm_differs += (y != x.exp().to_bits()) as u64;
                t.lanes_differ += (y != lane.to_bits()) as u64;
                // The fast path only (|x| < 88).
                if (x.to_bits() >> 20) & 0x7ff < 0x42b {
                    for (k, (n, first)) in t.split.iter_mut().enumerate() {
                        if exp_split(*x, k).to_bits() != y {
                            *n += 1;
                            if first.len() < 4 {
                                first.push(x.to_bits());
                            }
                        }
                    }
                }
            }
            t
        })
        .reduce(Tally::default, |mut a, b| {
            a.libm_differs += b.libm_differs;
            a.lanes_differ += b.lanes_differ;
            for (s, o) in a.split.iter_mut().zip(b.split) {
                s.0 += o.0;
                s.1.extend(o.1);
                s.1.sort_unstable();
                s.1.truncate(4);
            }
            a
        });
    println!("all 2^32 floats, {:.0} s", t0.elapsed().as_secs_f64());
    println!("differ from libm's expf: {}", tally.libm_differs);
    println!(
        "eight-lane path differs from the scalar: {}",
        tally.lanes_differ
    );
    for (k, (n, first)) in tally.split.iter().enumerate() {
        let hex: Vec<String> = first.iter().map(|b| format!("0x{b:08x}")).collect();
        println!(
            "fused multiply-add {k} split: {n} inputs change, first {}",
            hex.join(", ")
        );
    }
}
