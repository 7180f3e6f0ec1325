//! Brute-force oracles for the AMM kernels on tiny models: every latent path is enumerated.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

use super::forward_backward::{forward_backward_on, has_avx2};
use super::gather::Gathered;
use super::params::Span;
use super::*;
use crate::error::CoreError;

struct Model {
    k: usize,
    s: usize,
    a: usize,
    t_shape: [usize; 4],
    log_b: Vec<f64>,
    log_t: Vec<f64>,
    log_pi: Vec<f64>,
}

fn random_rows(rng: &mut Pcg64, rows: usize, width: usize, zero_p: f64) -> Vec<f64> {
    let mut v = Vec::with_capacity(rows * width);
    for _ in 0..rows {
        let mut row: Vec<f64> = (0..width)
            .map(|_| {
                if rng.gen::<f64>() < zero_p {
                    0.0
                } else {
                    rng.gen::<f64>() + 0.05
                }
            })
            .collect();
        if row.iter().all(|&x| x == 0.0) {
            row[0] = 1.0;
        }
        let s: f64 = row.iter().sum();
        v.extend(row.iter().map(|x| (x / s).ln()));
    }
    v
}

fn model(seed: u64, k: usize, s: usize, a: usize, t_shape: [usize; 4], zero_p: f64) -> Model {
    let mut rng = Pcg64::seed_from_u64(seed);
    let rows_t = t_shape[0] * t_shape[1] * t_shape[2];
    Model {
        k,
        s,
        a,
        t_shape,
        log_b: random_rows(&mut rng, 1, k, 0.0),
        log_t: random_rows(&mut rng, rows_t, k, zero_p),
        log_pi: random_rows(&mut rng, k * s, a, 0.0),
    }
}

impl Model {
    fn params(&self) -> LogParams<'_> {
        LogParams {
            log_b_x: &self.log_b,
            log_t_x: &self.log_t,
            t_x_shape: self.t_shape,
            log_pi: &self.log_pi,
            pi_shape: [self.k, self.s, self.a],
        }
    }
    fn t_index(&self, x: usize, s: usize, a: usize, x2: usize) -> usize {
        let [kx, sx, ax, k] = self.t_shape;
        let x = if kx > 1 { x } else { 0 };
        let s = if sx > 1 { s } else { 0 };
        let a = if ax > 1 { a } else { 0 };
        ((x * sx + s) * ax + a) * k + x2
    }
}

struct Data {
    s: Vec<i64>,
    a: Vec<i64>,
    offsets: Vec<i64>,
    x: Vec<i64>,
    c: Vec<i64>,
    p_c: f64,
}

fn data(seed: u64, m: &Model, lengths: &[usize], label_p: f64, cp_p: f64) -> Data {
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut d = Data {
        s: vec![],
        a: vec![],
        offsets: vec![0],
        x: vec![],
        c: vec![],
        p_c: 0.8,
    };
    for &n in lengths {
        for t in 0..n {
            d.s.push(rng.gen_range(0..m.s) as i64);
            d.a.push(rng.gen_range(0..m.a) as i64);
            let lab = rng.gen::<f64>() < label_p;
            d.x.push(if lab {
                rng.gen_range(0..m.k) as i64
            } else {
                -1
            });
            let cp = t + 1 < n && rng.gen::<f64>() < cp_p;
            d.c.push(if cp { rng.gen_range(0..2) } else { -1 });
        }
        d.offsets.push(d.s.len() as i64);
    }
    d
}

impl Data {
    fn traces(&self) -> Traces<'_> {
        Traces {
            s: &self.s,
            a: &self.a,
            offsets: &self.offsets,
            x: Some(&self.x),
            c: Some(&self.c),
            p_c: self.p_c,
        }
    }
}

struct Brute {
    log_z: Vec<f64>,
    gamma: Vec<f64>,
    u_b: Vec<f64>,
    u_t: Vec<f64>,
    u_pi: Vec<f64>,
    best: Vec<(f64, Vec<usize>)>,
}

/// Joint weight of every path (including clamping and psi), summed exhaustively.
fn brute(m: &Model, d: &Data) -> Brute {
    let k = m.k;
    let t_total = d.s.len();
    let mut out = Brute {
        log_z: vec![],
        gamma: vec![0.0; t_total * k],
        u_b: vec![0.0; k],
        u_t: vec![0.0; m.log_t.len()],
        u_pi: vec![0.0; k * m.s * m.a],
        best: vec![],
    };
    for w in d.offsets.windows(2) {
        let (lo, hi) = (w[0] as usize, w[1] as usize);
        let n = hi - lo;
        let mut paths = vec![];
        let mut z = 0.0;
        for code in 0..k.pow(n as u32) {
            let xs: Vec<usize> = (0..n).map(|t| (code / k.pow(t as u32)) % k).collect();
            let mut lw = m.log_b[xs[0]];
            for t in 0..n {
                let g = lo + t;
                if d.x[g] >= 0 && d.x[g] as usize != xs[t] {
                    lw = f64::NEG_INFINITY;
                }
                lw += m.log_pi[(xs[t] * m.s + d.s[g] as usize) * m.a + d.a[g] as usize];
                if t + 1 < n {
                    lw += m.log_t[m.t_index(xs[t], d.s[g] as usize, d.a[g] as usize, xs[t + 1])];
                    let same = xs[t] == xs[t + 1];
                    lw += match d.c[g] {
                        1 => if same { d.p_c } else { 1.0 - d.p_c }.ln(),
                        0 => if same { 1.0 - d.p_c } else { d.p_c }.ln(),
                        _ => 0.0,
                    };
                }
            }
            z += lw.exp();
            paths.push((lw, xs));
        }
        out.log_z.push(z.ln());
        let mut best = (f64::NEG_INFINITY, vec![]);
        for (lw, xs) in &paths {
            if *lw > best.0 {
                best = (*lw, xs.clone());
            }
            let p = (lw.exp()) / z;
            if p.is_nan() || p <= 0.0 {
                continue;
            }
            out.u_b[xs[0]] += p;
            for t in 0..n {
                let g = lo + t;
                out.gamma[g * k + xs[t]] += p;
                out.u_pi[(xs[t] * m.s + d.s[g] as usize) * m.a + d.a[g] as usize] += p;
                if t + 1 < n {
                    out.u_t[m.t_index(xs[t], d.s[g] as usize, d.a[g] as usize, xs[t + 1])] += p;
                }
            }
        }
        out.best.push(best);
    }
    out
}

fn assert_close(name: &str, got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len(), "{name}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            g == w || (g - w).abs() <= tol,
            "{name}[{i}]: got {g}, want {w}"
        );
    }
}

const SHAPES: [[usize; 4]; 4] = [[3, 2, 2, 3], [3, 1, 1, 3], [1, 2, 1, 3], [3, 1, 2, 3]];

#[test]
fn forward_backward_matches_brute_force() {
    for (i, shape) in SHAPES.iter().enumerate() {
        let m = model(10 + i as u64, 3, 2, 2, *shape, 0.2);
        let d = data(20 + i as u64, &m, &[5, 1, 4, 6], 0.2, 0.5);
        let bf = brute(&m, &d);
        let r = forward_backward(&d.traces(), &m.params(), true).unwrap();
        assert!(bf.log_z.iter().filter(|z| z.is_finite()).count() >= 2);
        assert_close("log_z", &r.log_normalizer, &bf.log_z, 1e-9);
        assert_close("gamma", r.gamma.as_ref().unwrap(), &bf.gamma, 1e-9);
        assert_close("u_b", &r.counts.b_x, &bf.u_b, 1e-9);
        assert_close("u_t", &r.counts.t_x, &bf.u_t, 1e-9);
        assert_close("u_pi", &r.counts.pi, &bf.u_pi, 1e-9);
    }
}

#[test]
fn generic_k_path_matches_brute_force() {
    // K = 7 has no specialised instance: this runs the dynamic-K kernel.
    let m = model(50, 7, 2, 2, [7, 2, 1, 7], 0.1);
    let d = data(51, &m, &[4, 3, 2], 0.2, 0.5);
    let bf = brute(&m, &d);
    let r = forward_backward(&d.traces(), &m.params(), true).unwrap();
    assert_close("log_z", &r.log_normalizer, &bf.log_z, 1e-9);
    assert_close("gamma", r.gamma.as_ref().unwrap(), &bf.gamma, 1e-9);
    assert_close("u_t", &r.counts.t_x, &bf.u_t, 1e-9);
    assert_close("u_pi", &r.counts.pi, &bf.u_pi, 1e-9);
}

#[test]
fn viterbi_matches_brute_force() {
    for (i, shape) in SHAPES.iter().enumerate() {
        let m = model(30 + i as u64, 3, 2, 2, *shape, 0.2);
        let d = data(40 + i as u64, &m, &[6, 2, 5], 0.2, 0.5);
        let bf = brute(&m, &d);
        let r = viterbi(&d.traces(), &m.params()).unwrap();
        for (i, w) in d.offsets.windows(2).enumerate() {
            let path: Vec<usize> = r.path[w[0] as usize..w[1] as usize]
                .iter()
                .map(|&x| x as usize)
                .collect();
            assert_close("log_prob", &r.log_prob[i..=i], &[bf.best[i].0], 1e-9);
            if bf.best[i].0.is_finite() {
                assert_eq!(path, bf.best[i].1);
            } else {
                assert!(r.path[w[0] as usize..w[1] as usize]
                    .iter()
                    .all(|&x| x == -1));
            }
        }
    }
}

#[test]
fn long_trace_stays_finite_and_impossible_trace_is_neg_inf() {
    let m = model(1, 4, 3, 5, [4, 3, 5, 4], 0.0);
    let d = data(2, &m, &[100_000], 0.01, 0.01);
    let r = forward_backward(&d.traces(), &m.params(), true).unwrap();
    assert!(r.log_normalizer[0].is_finite() && r.log_normalizer[0] < -1e4);
    assert!(r.gamma.unwrap().iter().all(|g| g.is_finite()));
    let total: f64 = r.counts.pi.iter().sum();
    assert!((total - 100_000.0).abs() < 1e-6);

    // Action 0 impossible in every latent state: the trace has no path.
    let mut m2 = model(3, 2, 1, 2, [2, 1, 1, 2], 0.0);
    m2.log_pi = vec![f64::NEG_INFINITY, 0.0, f64::NEG_INFINITY, 0.0];
    let d2 = Data {
        s: vec![0, 0, 0, 0],
        a: vec![1, 0, 1, 1],
        offsets: vec![0, 2, 4],
        x: vec![-1; 4],
        c: vec![-1; 4],
        p_c: 0.9,
    };
    let r2 = forward_backward(&d2.traces(), &m2.params(), true).unwrap();
    assert_eq!(r2.log_normalizer[0], f64::NEG_INFINITY);
    assert!(r2.log_normalizer[1].is_finite());
    assert!(r2.gamma.unwrap().iter().all(|g| !g.is_nan()));
    assert!(r2.counts.t_x.iter().all(|g| !g.is_nan()));
    let v = viterbi(&d2.traces(), &m2.params()).unwrap();
    assert_eq!(&v.path[..2], &[-1, -1]);
    assert_eq!(v.log_prob[0], f64::NEG_INFINITY);
}

#[test]
fn results_do_not_depend_on_thread_count() {
    let m = model(5, 3, 4, 3, [3, 4, 1, 3], 0.1);
    let lengths: Vec<usize> = (0..300).map(|i| 20 + i % 37).collect();
    let d = data(6, &m, &lengths, 0.05, 0.1);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            (
                forward_backward(&d.traces(), &m.params(), true).unwrap(),
                ffbs(&d.traces(), &m.params(), 7).unwrap(),
            )
        })
    };
    let (a, b) = (run(1), run(3));
    assert_eq!(a.0, b.0);
    assert_eq!(a.1, b.1);
}

#[test]
fn avx2_and_baseline_kernels_agree_bitwise() {
    if !has_avx2() {
        eprintln!("this CPU has no AVX2: only the baseline kernels run here");
        return;
    }
    // Each compiled K (2..6, 8), the general one (7), with and without labels and
    // change-points (the two kernel families), on gathered and whole tables.
    for (seed, k, lengths, aux) in [
        (1, 2, vec![30; 40], 0.0),
        (2, 5, vec![25; 300], 0.0),
        (3, 5, vec![25; 300], 0.2),
        (4, 7, vec![18; 60], 0.1),
        (5, 3, vec![1, 2, 40], 0.3),
        (6, 8, vec![12; 20], 0.0),
    ] {
        let m = model(seed, k, 4, 3, [k, 4, 3, k], 0.1);
        let d = data(seed + 10, &m, &lengths, aux, aux);
        let run = |avx2| forward_backward_on(&d.traces(), &m.params(), true, avx2).unwrap();
        assert_eq!(
            run(true),
            run(false),
            "K = {k}, labels and change-points {aux}"
        );
    }
}

#[test]
fn ffbs_frequencies_match_posterior() {
    let m = model(8, 2, 2, 2, [2, 2, 2, 2], 0.0);
    let d = data(9, &m, &[4], 0.25, 0.5);
    let bf = brute(&m, &d);
    let reps = 20_000usize;
    // Many copies of one trace in one call: each copy draws from its own stream.
    let mut big = Data {
        s: d.s.repeat(reps),
        a: d.a.repeat(reps),
        offsets: (0..=reps as i64).map(|i| i * 4).collect(),
        x: d.x.repeat(reps),
        c: d.c.repeat(reps),
        p_c: d.p_c,
    };
    let x = ffbs(&big.traces(), &m.params(), 11).unwrap();
    let mut freq = vec![0.0; 4 * 2];
    for (t, &xt) in x.iter().enumerate() {
        freq[(t % 4) * 2 + xt as usize] += 1.0 / reps as f64;
    }
    assert_close("ffbs marginals", &freq, &bf.gamma, 0.02);
    assert_eq!(x, ffbs(&big.traces(), &m.params(), 11).unwrap());
    big.p_c = 0.8;
    assert_ne!(x, ffbs(&big.traces(), &m.params(), 12).unwrap());
}

#[test]
fn sample_is_seeded_and_in_range() {
    let b_x = [0.3, 0.7];
    let t_x = [0.9, 0.1, 0.2, 0.8];
    let t_s = [0.5, 0.5, 1.0, 0.0, 0.0, 1.0, 0.5, 0.5];
    let pi = [0.6, 0.4, 0.1, 0.9, 0.2, 0.8, 0.7, 0.3];
    let b_s = [1.0, 0.0];
    let p = ModelParams {
        b_x: &b_x,
        t_x: &t_x,
        t_x_shape: [2, 1, 1, 2],
        t_s: &t_s,
        pi: &pi,
        pi_shape: [2, 2, 2],
        b_s: &b_s,
    };
    let a = sample(&p, 2000, 50, 3).unwrap();
    assert_eq!(a, sample(&p, 2000, 50, 3).unwrap());
    assert!(a.s.iter().step_by(50).all(|&s| s == 0));
    let x0: f64 = a.x.iter().step_by(50).map(|&x| x as f64).sum::<f64>() / 2000.0;
    assert!((x0 - 0.7).abs() < 0.04, "x0 frequency {x0}");
    let mut bad = p;
    bad.t_x_shape = [2, 2, 1, 2];
    assert!(
        matches!(sample(&bad, 1, 1, 0), Err(CoreError::InvalidModel { name, .. }) if name == "T_x")
    );
}

#[test]
fn bad_inputs_name_the_argument() {
    let m = model(1, 2, 2, 2, [2, 1, 1, 2], 0.0);
    let d = data(2, &m, &[3, 2], 0.0, 0.0);
    let name_of = |r: crate::Result<Smoothed>| match r {
        Err(CoreError::InvalidModel { name, .. })
        | Err(CoreError::InvalidData { name, .. })
        | Err(CoreError::InvalidConfig { name, .. }) => name,
        other => panic!("expected an error, got {other:?}"),
    };
    let mut p = m.params();
    p.t_x_shape = [2, 3, 1, 2];
    assert_eq!(name_of(forward_backward(&d.traces(), &p, false)), "log_T_x");
    let nan = vec![f64::NAN; 2];
    let mut p = m.params();
    p.log_b_x = &nan;
    assert_eq!(name_of(forward_backward(&d.traces(), &p, false)), "log_b_x");
    let mut tr = d.traces();
    let s_bad = vec![0, 1, 2, 0, 0];
    tr.s = &s_bad;
    assert_eq!(name_of(forward_backward(&tr, &m.params(), false)), "s");
    let mut tr = d.traces();
    let off_bad = vec![0, 3, 3, 5];
    tr.offsets = &off_bad;
    assert_eq!(
        name_of(forward_backward(&tr, &m.params(), false)),
        "offsets"
    );
    let mut tr = d.traces();
    let c_bad = vec![1, -1, -1, -1, -1];
    tr.c = Some(&c_bad);
    tr.p_c = 0.3;
    assert_eq!(name_of(forward_backward(&tr, &m.params(), false)), "p_c");
    let mut tr = d.traces();
    let x_bad = vec![0, 2, -1, -1, -1];
    tr.x = Some(&x_bad);
    assert_eq!(name_of(forward_backward(&tr, &m.params(), false)), "x");
}

/// Textbook scaled forward-backward over the whole (un-gathered) tables, one trace at a time,
/// each step normalised before use: the dense reference of the gathered kernels.
// Index loops mirror the equations' subscripts.
#[allow(clippy::needless_range_loop)]
fn dense_reference(m: &Model, d: &Data) -> Smoothed {
    let k = m.k;
    let e = |g: usize, j: usize| {
        if d.x[g] >= 0 && d.x[g] as usize != j {
            return 0.0;
        }
        m.log_pi[(j * m.s + d.s[g] as usize) * m.a + d.a[g] as usize].exp()
    };
    let tr = |g: usize, i: usize, j: usize| {
        let f = match d.c[g] {
            1 if i == j => d.p_c,
            1 => 1.0 - d.p_c,
            0 if i == j => 1.0 - d.p_c,
            0 => d.p_c,
            _ => 1.0,
        };
        m.log_t[m.t_index(i, d.s[g] as usize, d.a[g] as usize, j)].exp() * f
    };
    let mut out = Smoothed {
        log_normalizer: vec![],
        gamma: Some(vec![0.0; d.s.len() * k]),
        counts: ExpectedCounts {
            b_x: vec![0.0; k],
            t_x: vec![0.0; m.log_t.len()],
            pi: vec![0.0; k * m.s * m.a],
        },
    };
    for w in d.offsets.windows(2) {
        let (lo, hi) = (w[0] as usize, w[1] as usize);
        let n = hi - lo;
        let mut al = vec![vec![0.0; k]; n];
        let mut cs = vec![0.0; n];
        let mut lz = 0.0;
        for t in 0..n {
            for j in 0..k {
                al[t][j] = e(lo + t, j)
                    * if t == 0 {
                        m.log_b[j].exp()
                    } else {
                        (0..k).map(|i| al[t - 1][i] * tr(lo + t - 1, i, j)).sum()
                    };
            }
            cs[t] = al[t].iter().sum();
            lz += cs[t].ln();
            let c = cs[t];
            al[t].iter_mut().for_each(|v| *v /= c);
        }
        if !lz.is_finite() {
            out.log_normalizer.push(f64::NEG_INFINITY);
            continue;
        }
        out.log_normalizer.push(lz);
        let mut be = vec![1.0; k];
        for t in (0..n).rev() {
            let g = lo + t;
            for j in 0..k {
                let gm = al[t][j] * be[j];
                out.gamma.as_mut().unwrap()[g * k + j] = gm;
                out.counts.pi[(j * m.s + d.s[g] as usize) * m.a + d.a[g] as usize] += gm;
                if t == 0 {
                    out.counts.b_x[j] += gm;
                }
            }
            if t == 0 {
                break;
            }
            let mut prev = vec![0.0; k];
            for i in 0..k {
                for j in 0..k {
                    let v = tr(g - 1, i, j) * e(g, j) * be[j] / cs[t];
                    prev[i] += v;
                    let idx = m.t_index(i, d.s[g - 1] as usize, d.a[g - 1] as usize, j);
                    out.counts.t_x[idx] += al[t - 1][i] * v;
                }
            }
            be = prev;
        }
    }
    out
}

/// `got` equals `want` within `rel` of the largest magnitude of `want`.
fn assert_rel(name: &str, got: &[f64], want: &[f64], rel: f64) {
    let scale = want.iter().fold(1e-300f64, |m, v| m.max(v.abs()));
    assert_close(name, got, want, rel * scale);
}

fn assert_matches_reference(what: &str, m: &Model, d: &Data) {
    let want = dense_reference(m, d);
    let got = forward_backward(&d.traces(), &m.params(), true).unwrap();
    assert_eq!(got.log_normalizer.len(), want.log_normalizer.len());
    for (i, (g, w)) in got
        .log_normalizer
        .iter()
        .zip(&want.log_normalizer)
        .enumerate()
    {
        assert!(
            g == w || (g - w).abs() <= 1e-12 * w.abs().max(1.0),
            "{what}: log_z[{i}]: got {g}, want {w}"
        );
    }
    let tag = |n: &str| format!("{what}: {n}");
    let (gg, wg) = (got.gamma.unwrap(), want.gamma.unwrap());
    assert_rel(&tag("gamma"), &gg, &wg, 1e-12);
    assert_rel(&tag("u_b"), &got.counts.b_x, &want.counts.b_x, 1e-12);
    assert_rel(&tag("u_t"), &got.counts.t_x, &want.counts.t_x, 1e-12);
    assert_rel(&tag("u_pi"), &got.counts.pi, &want.counts.pi, 1e-12);
    // FFBS runs the same forward pass: its paths stay inside the posterior's support.
    let x = ffbs(&d.traces(), &m.params(), 3).unwrap();
    for (t, &xt) in x.iter().enumerate() {
        if xt >= 0 {
            assert!(wg[t * m.k + xt as usize] > 0.0, "{what}: ffbs step {t}");
        }
    }
}

/// Every tied `T_x` shape `(K|1, S|1, A|1, K)`, on traces that visit a few blocks of large
/// tables (gathered path) and on traces that visit every block (whole-table path).
#[test]
fn gathered_and_whole_tables_match_dense_reference() {
    for (k, s, a) in [(3, 40, 30), (5, 3, 2), (7, 4, 3)] {
        for bits in 0..8 {
            let shape = [
                if bits & 1 != 0 { k } else { 1 },
                if bits & 2 != 0 { s } else { 1 },
                if bits & 4 != 0 { a } else { 1 },
                k,
            ];
            let m = model(100 + bits, k, s, a, shape, 0.1);
            let lengths: Vec<usize> = (0..40).map(|i| 1 + (i * 7) % 23).collect();
            let d = data(200 + bits, &m, &lengths, 0.1, 0.2);
            assert_matches_reference(&format!("K={k} S={s} A={a} T_x {shape:?}"), &m, &d);
        }
    }
}

/// Tables whose finite entries span more than one shift can serve (an entry 500 nats below
/// the rest in `T_x` and in `pi`) take a shift per block, on both paths, and match the
/// reference as well.
#[test]
fn wide_tables_match_dense_reference() {
    for (k, s, a, lengths) in [(3, 40, 30, vec![5, 9, 3]), (4, 3, 2, vec![60; 30])] {
        let mut m = model(21, k, s, a, [k, s, a, k], 0.0);
        m.log_t[1] -= 500.0;
        m.log_pi[2] -= 500.0;
        assert!(Span::of(&m.log_pi).shift().is_none());
        assert!(Span::of(&m.log_t).shift().is_none());
        let d = data(22, &m, &lengths, 0.1, 0.2);
        assert_matches_reference(&format!("wide tables, S = {s}"), &m, &d);
    }
    // And the narrow tables of the other tests get one shift, their maximum (-inf entries,
    // zero_p = 0.3 of them, do not count; a table of -inf only takes 0).
    let m = model(23, 3, 4, 5, [3, 4, 5, 3], 0.3);
    assert!(m.log_t.contains(&f64::NEG_INFINITY));
    for v in [&m.log_pi, &m.log_t] {
        let max = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(Span::of(v).shift(), Some(max));
    }
    assert_eq!(Span::of(&[f64::NEG_INFINITY; 7]).shift(), Some(0.0));
    assert_eq!(Span::of(&[-1.0, -201.5, -3.0]).shift(), None);
    assert_eq!(
        Span::of(&[-1.0, -199.5, f64::NEG_INFINITY]).shift(),
        Some(-1.0)
    );
}

/// An `s` or `a` out of range, negative or too large, is reported with its entry whether
/// the call converts the whole tables (the kernel checks the indices as it reads them) or
/// gathers the visited blocks (checked before gathering).
#[test]
fn out_of_range_indices_are_reported_on_both_paths() {
    // 2 x 2 x 2 tables and 50 steps: the whole tables; 2 x 40 x 30 and 5 steps: gathered.
    for (s, a, lengths) in [(2, 2, [30, 20]), (40, 30, [3, 2])] {
        let m = model(31, 2, s, a, [2, s, a, 2], 0.0);
        let d = data(32, &m, &lengths, 0.0, 0.0);
        let dims = m.params().check().unwrap();
        let whole = Gathered::new(&m.params(), dims, &d.traces())
            .unwrap()
            .is_whole();
        assert_eq!(whole, s == 2, "S = {s}: {dims:?}");
        for (name, at, v) in [("s", 3, s as i64), ("s", 1, -1), ("a", 4, a as i64)] {
            let mut bad = if name == "s" {
                d.s.clone()
            } else {
                d.a.clone()
            };
            bad[at] = v;
            let mut tr = d.traces();
            if name == "s" {
                tr.s = &bad;
            } else {
                tr.a = &bad;
            }
            match forward_backward(&tr, &m.params(), false) {
                Err(CoreError::InvalidData { name: got, message }) => {
                    assert_eq!(got, name);
                    assert!(message.contains(&format!("entry {at} is {v}")), "{message}");
                }
                other => panic!("S = {s}: expected an error for {name}, got {other:?}"),
            }
        }
    }
}

/// One short trace on a large model (the gathered path at K = 20, no labels) and many
/// traces on a small one (several lanes, every block visited).
#[test]
fn small_and_large_calls_match_dense_reference() {
    let m = model(7, 20, 50, 100, [20, 50, 100, 20], 0.0);
    let mut d = data(8, &m, &[200], 0.0, 0.0);
    d.x.fill(-1);
    assert_matches_reference("one trace, K = 20", &m, &d);
    let m = model(9, 5, 6, 4, [5, 6, 4, 5], 0.05);
    let lengths: Vec<usize> = (0..400).map(|i| 50 + i % 61).collect();
    let d = data(10, &m, &lengths, 0.02, 0.05);
    assert_matches_reference("400 traces, K = 5", &m, &d);
}

/// Steps of tiny scale (an emission far below the others) take the eagerly normalised
/// order of the forward pass and still match the reference.
#[test]
fn tiny_scales_match_dense_reference() {
    // Action 1 in state 0 is e^-276 (about 1e-120) times as likely as elsewhere: steps with
    // a = 1 after a confident x = 0 have scales near 1e-120, and pi then takes a shift per
    // block. At e^-199 (1e-86) the table still takes one shift, and the scales are as tiny.
    for (low, flat) in [(-276.0, false), (-199.0, true)] {
        let mut m = model(11, 3, 2, 2, [3, 2, 2, 3], 0.0);
        for si in 0..2 {
            m.log_pi[si * 2 + 1] = low;
        }
        assert_eq!(Span::of(&m.log_pi).shift().is_some(), flat);
        m.log_b = vec![0.0, f64::NEG_INFINITY, f64::NEG_INFINITY];
        let d = data(12, &m, &[30, 30, 30], 0.0, 0.0);
        assert_matches_reference(&format!("tiny scales, ln pi = {low}"), &m, &d);
    }
}
