//! `exp` of a whole slice, in place, in code the compiler vectorises: the kernels
//! exponentiate every table entry a call uses (up to a few hundred thousand), and the C
//! library's scalar `exp` was about 5 % of an E-step.
//!
//! The usual reduction `x = n ln 2 + r`, `|r| <= ln 2 / 2`, with `n` rounded by the
//! 1.5 * 2^52 trick and `ln 2` split in two (Cody and Waite), so that `r` is exact to
//! rounding; `e^r` by its Taylor polynomial to degree 13 (truncation below 5e-18 on that
//! interval), evaluated by Estrin's scheme; `2^n` built from its exponent bits. Plain
//! multiplications and additions (no fused multiply-add), so every CPU gives the same bits,
//! with or without the AVX2 path. Within 2 ulp of the C library's `exp` (tested). Entries
//! whose result would be subnormal or infinite take the C library's `exp`; below `-745.2`
//! (and at `-inf`) the result is 0, as there.

/// The fast path's range: `2^n` stays a normal number.
const LO: f64 = -708.0;
const HI: f64 = 709.0;
/// Below this `exp` rounds to 0 (the smallest subnormal is `e^-744.4`).
const ZERO_BELOW: f64 = -745.2;

const LOG2E: f64 = std::f64::consts::LOG2_E;
/// `ln 2` in two parts; the first has its low 32 bits zero, so `n * LN2_HI` is exact.
const LN2_HI: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000);
const LN2_LO: f64 = f64::from_bits(0x3DEA_39EF_3579_3C76);
/// Adding it rounds a double of magnitude below 2^51 to an integer, held in the low bits.
const ROUND: f64 = 6_755_399_441_055_744.0;

/// `1 / k!` for `k = 0, .., 13`.
const TAYLOR: [f64; 14] = {
    let mut c = [1.0; 14];
    let mut k = 2;
    while k < 14 {
        c[k] = c[k - 1] / k as f64;
        k += 1;
    }
    c
};

/// `e^x` for `LO <= x <= HI`, without branches. The polynomial by Estrin's scheme: its
/// dependent chain is four products deep rather than Horner's thirteen.
#[inline(always)]
fn exp_normal(x: f64) -> f64 {
    let t = x * LOG2E + ROUND;
    let n = t - ROUND;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let c = &TAYLOR;
    let (r2, pair) = (r * r, |i: usize| c[i] + c[i + 1] * r);
    let r4 = r2 * r2;
    let q0 = pair(0) + pair(2) * r2;
    let q1 = pair(4) + pair(6) * r2;
    let q2 = pair(8) + pair(10) * r2;
    let p = (q0 + q1 * r4) + (q2 + pair(12) * r4) * (r4 * r4);
    let ni = (t.to_bits() as i64).wrapping_sub(ROUND.to_bits() as i64);
    p * f64::from_bits((ni.wrapping_add(1023) as u64) << 52)
}

/// Entries per pass: a chunk is scanned for entries outside the fast range (rare), then
/// exponentiated without branches.
const CHUNK: usize = 64;

/// Whether `exp(x)` needs the C library: a subnormal or an infinite result.
#[inline(always)]
fn needs_libm(x: f64) -> bool {
    (ZERO_BELOW..LO).contains(&x) | (x > HI)
}

/// `e^x` by the fast path: 0 below [`ZERO_BELOW`], else [`exp_normal`] of `x` held in range.
#[inline(always)]
fn exp_fast(x: f64) -> f64 {
    let e = exp_normal(x.clamp(LO, HI));
    if x < ZERO_BELOW {
        0.0
    } else {
        e
    }
}

#[inline(always)]
fn exp_chunks(v: &mut [f64]) {
    for ch in v.chunks_mut(CHUNK) {
        if ch.iter().fold(false, |acc, &x| acc | needs_libm(x)) {
            for y in ch.iter_mut() {
                *y = if needs_libm(*y) {
                    y.exp()
                } else {
                    exp_fast(*y)
                };
            }
        } else {
            ch.iter_mut().for_each(|y| *y = exp_fast(*y));
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn exp_chunks_avx2(v: &mut [f64]) {
    exp_chunks(v)
}

/// `v[i] = e^v[i]` for every entry (NaN stays NaN).
pub(crate) fn exp_in_place(v: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        unsafe { exp_chunks_avx2(v) };
        return;
    }
    exp_chunks(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> f64 {
        if a == b {
            return 0.0;
        }
        let ulp = f64::from_bits(b.abs().to_bits() + 1) - b.abs();
        ((a - b) / ulp).abs()
    }

    #[test]
    fn matches_the_c_library_within_2_ulp_over_the_range() {
        let mut xs: Vec<f64> = (0..200_001)
            .map(|i| -750.0 + i as f64 * 0.00730019)
            .collect();
        xs.extend([
            0.0, -0.0, 1e-300, -1e-300, LO, HI, -708.4, -744.0, -745.1, -745.3, 709.7,
        ]);
        xs.extend([f64::NEG_INFINITY, 710.0, -1e308]);
        let mut got = xs.clone();
        exp_in_place(&mut got);
        let mut portable = xs.clone();
        exp_chunks(&mut portable);
        for ((&x, &g), &p) in xs.iter().zip(&got).zip(&portable) {
            let want = x.exp();
            assert_eq!(g.to_bits(), p.to_bits(), "x = {x}: the paths differ");
            if want == 0.0 || want.is_infinite() || want < f64::MIN_POSITIVE {
                assert_eq!(g, want, "x = {x}");
            } else {
                assert!(ulps(g, want) <= 2.0, "x = {x}: {g} against {want}");
            }
        }
    }

    #[test]
    fn keeps_nan() {
        let mut v = vec![f64::NAN, 0.0];
        exp_in_place(&mut v);
        assert!(v[0].is_nan() && v[1] == 1.0);
    }
}
