//! Log-gamma and the polygammas `psi`, `psi'`, `psi''` for `x > 0`, as the CVI row problem
//! (thesis Eq. 4.34) needs them: `L` uses `lnGamma` and `psi`, its gradient `psi'`, the
//! Newton step `psi''`.
//!
//! Each is carried by its recurrence (`f(x) = f(x + 1) + ...`) to `x >= 10`, where the
//! asymptotic series with the Bernoulli numbers `B_2 .. B_14` is exact to rounding: the same
//! scheme as `trigamma_tetragamma` of `python/adacorl/amm/cvi/problem.py`, so the Rust and
//! numpy solvers see the same derivatives (relative error below about 2e-15 for `psi'`,
//! 2e-14 for `psi''`; `lnGamma` and `psi` to about 1e-15 absolute near their roots).

/// Bernoulli numbers `B_2, B_4, .., B_14`.
const BERNOULLI: [f64; 7] = [
    1.0 / 6.0,
    -1.0 / 30.0,
    1.0 / 42.0,
    -1.0 / 30.0,
    5.0 / 66.0,
    -691.0 / 2730.0,
    7.0 / 6.0,
];

/// Where the asymptotic series takes over.
const SHIFT: f64 = 10.0;

/// `(psi'(x), psi''(x))` for `x > 0`.
pub fn trigamma_tetragamma(x: f64) -> (f64, f64) {
    let (mut t1, mut t2) = (0.0, 0.0);
    let mut y = x;
    while y < SHIFT {
        let inv = 1.0 / y;
        let inv2 = inv * inv;
        t1 += inv2;
        t2 -= 2.0 * inv2 * inv;
        y += 1.0;
    }
    let inv = 1.0 / y;
    let inv2 = inv * inv;
    let (mut s1, mut s2) = (0.0, 0.0);
    for k in (1..=BERNOULLI.len()).rev() {
        s1 = s1 * inv2 + BERNOULLI[k - 1];
        s2 = s2 * inv2 + BERNOULLI[k - 1] * (2 * k + 1) as f64;
    }
    t1 += inv + 0.5 * inv2 + inv2 * inv * s1;
    t2 += -inv2 - inv2 * inv - inv2 * inv2 * s2;
    (t1, t2)
}

/// `psi'(x)` for `x > 0`.
pub fn trigamma(x: f64) -> f64 {
    trigamma_tetragamma(x).0
}

/// `psi(x)` for `x > 0`: `psi(x) = psi(x + 1) - 1/x`, then
/// `ln y - 1/(2y) - sum_k B_2k / (2k y^2k)`.
pub fn digamma(x: f64) -> f64 {
    let mut acc = 0.0;
    let mut y = x;
    while y < SHIFT {
        acc -= 1.0 / y;
        y += 1.0;
    }
    let inv2 = 1.0 / (y * y);
    let mut s = 0.0;
    for k in (1..=BERNOULLI.len()).rev() {
        s = s * inv2 + BERNOULLI[k - 1] / (2 * k) as f64;
    }
    acc + y.ln() - 0.5 / y - inv2 * s
}

/// `lnGamma(x)` for `x > 0`: `lnGamma(x) = lnGamma(x + n) - ln(x (x + 1) .. (x + n - 1))`,
/// then Stirling's series `(y - 1/2) ln y - y + ln(2 pi) / 2 + sum_k B_2k / (2k (2k-1)
/// y^(2k-1))`.
pub fn ln_gamma(x: f64) -> f64 {
    let mut prod = 1.0;
    let mut y = x;
    while y < SHIFT {
        prod *= y;
        y += 1.0;
    }
    let inv = 1.0 / y;
    let inv2 = inv * inv;
    let mut s = 0.0;
    for k in (1..=BERNOULLI.len()).rev() {
        s = s * inv2 + BERNOULLI[k - 1] / ((2 * k) * (2 * k - 1)) as f64;
    }
    const HALF_LN_2PI: f64 = 0.918_938_533_204_672_8;
    (y - 0.5) * y.ln() - y + HALF_LN_2PI + inv * s - prod.ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(got: f64, want: f64, tol: f64) {
        assert!(
            (got - want).abs() <= tol * (1.0 + want.abs()),
            "got {got}, want {want}"
        );
    }

    #[test]
    fn known_values() {
        // psi(1) = -gamma, psi'(1) = pi^2 / 6, psi''(1) = -2 zeta(3), lnGamma(0.5) = ln sqrt(pi)
        let euler = 0.577_215_664_901_532_9;
        close(digamma(1.0), -euler, 1e-15);
        close(digamma(0.5), -euler - 2.0 * std::f64::consts::LN_2, 1e-15);
        let (t1, t2) = trigamma_tetragamma(1.0);
        close(t1, std::f64::consts::PI.powi(2) / 6.0, 1e-15);
        close(t2, -2.0 * 1.202_056_903_159_594_3, 1e-14);
        close(ln_gamma(0.5), 0.5 * std::f64::consts::PI.ln(), 1e-15);
        close(ln_gamma(1.0), 0.0, 4e-15);
        close(ln_gamma(2.0), 0.0, 4e-15);
        // lnGamma(101) = ln(100!)
        let ln_fact: f64 = (1..=100).map(|v| (v as f64).ln()).sum();
        close(ln_gamma(101.0), ln_fact, 1e-14);
    }

    #[test]
    fn recurrences_hold_across_the_shift() {
        for &x in &[1e-8, 0.3, 2.5, 9.5, 9.999, 10.0, 37.0, 1e6] {
            // the sums cancel for small x: compare on the scale of their terms
            let d = digamma(x);
            close(
                digamma(x + 1.0) / (1.0 + d.abs()),
                (d + 1.0 / x) / (1.0 + d.abs()),
                1e-14,
            );
            let l = ln_gamma(x);
            close(
                ln_gamma(x + 1.0) / (1.0 + l.abs()),
                (l + x.ln()) / (1.0 + l.abs()),
                1e-14,
            );
            let ((a1, a2), (b1, b2)) = (trigamma_tetragamma(x), trigamma_tetragamma(x + 1.0));
            close(a1, b1 + 1.0 / (x * x), 1e-14);
            close(a2, b2 - 2.0 / (x * x * x), 1e-13);
        }
    }
}
