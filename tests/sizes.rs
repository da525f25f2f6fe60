//! Size distributions drawn as the scene asks: 10⁵ lognormal sizes, given by number or by
//! volume, against the target distribution's closed form (Kolmogorov–Smirnov distance
//! below the 99% critical value), and the realised d10/d50/d90 granpack reports.
//!
//! The targets are written here from the numbers a user gives (median and σ_g, or
//! d10/d50/d90, of the weighting named), with Φ by quadrature: the scene's conversion to
//! the number-weighted form it draws from (Hatch–Choate) is what is tested, not
//! restated.

use granpack::analysis::{psd, Alone};
use granpack::config::{from_text, Scene};
use granpack::engine::init::diameters;

const N: usize = 100_000;

/// Φ(x): a table of Φ every 1e-3 from -12 to 12, by Simpson's rule on the standard
/// normal density step by step, read with linear interpolation (within 3e-8).
fn phi(x: f64) -> f64 {
    use std::sync::OnceLock;
    const H: f64 = 1e-3;
    static TABLE: OnceLock<Vec<f64>> = OnceLock::new();
    let table = TABLE.get_or_init(|| {
        let f = |t: f64| (-0.5 * t * t).exp() / (2.0 * std::f64::consts::PI).sqrt();
        let mut t = vec![0.0];
        for k in 0..24_000 {
            let a = -12.0 + k as f64 * H;
            let last = t[k];
            t.push(last + H / 6.0 * (f(a) + 4.0 * f(a + 0.5 * H) + f(a + H)));
        }
        t
    });
    let u = (x + 12.0) / H;
    if u <= 0.0 {
        return 0.0;
    }
    let k = u.floor() as usize;
    if k + 1 >= table.len() {
        return 1.0;
    }
    let w = u - k as f64;
    table[k] * (1.0 - w) + table[k + 1] * w
}

/// The scene of `particles` (TOML lines of [particles]) and the sizes it draws.
fn drawn(particles: &str) -> (Scene, Vec<f64>) {
    let text = format!("[particles]\ncount = {N}\n{particles}\n[box]\nsize = [1e-2, 1e-2, 1e-2]\n");
    let scene = Scene::new(&from_text(&text, "sizes.toml", &[]).unwrap()).unwrap();
    let p = &scene.particles;
    let d = diameters(p.distribution, p.mean_diameter, p.count, scene.run.seed);
    (scene, d)
}

/// The KS distance of the sample `d`, each weighted by `w(d)`, from the cdf `target`.
/// Weighted, the sample counts as n_eff = (Σw)² / Σw² draws.
fn ks(d: &[f64], w: impl Fn(f64) -> f64, target: impl Fn(f64) -> f64) -> (f64, f64) {
    let mut s: Vec<f64> = d.to_vec();
    s.sort_by(f64::total_cmp);
    let total: f64 = s.iter().map(|&x| w(x)).sum();
    let squares: f64 = s.iter().map(|&x| w(x) * w(x)).sum();
    let (mut below, mut dist) = (0.0, 0.0f64);
    for &x in &s {
        let f = target(x);
        let before = below / total;
        below += w(x);
        dist = dist.max((f - before).abs()).max((below / total - f).abs());
    }
    (dist, total * total / squares)
}

/// The 99% critical value of the KS distance for n draws (asymptotic, 1.628 / √n).
fn critical(n: f64) -> f64 {
    1.628 / n.sqrt()
}

/// A truncated lognormal's cdf in ln d ~ N(mu, sigma²) cut to [lo, hi].
fn lognormal_cdf(mu: f64, sigma: f64, lo: f64, hi: f64) -> impl Fn(f64) -> f64 {
    let z = move |d: f64| (d.ln() - mu) / sigma;
    let (a, b) = (phi(z(lo)), phi(z(hi)));
    move |d: f64| ((phi(z(d.clamp(lo, hi))) - a) / (b - a)).clamp(0.0, 1.0)
}

#[test]
fn lognormal_by_number_matches_its_cdf() {
    let (median, gsd, t) = (40e-6f64, 1.5f64, 2.5);
    let (_, d) = drawn(&format!(
        "distribution = \"lognormal\"\nmedian_diameter = {median:e}\ngeometric_std = {gsd}\ntruncation_sigmas = {t}"
    ));
    let (mu, sigma) = (median.ln(), gsd.ln());
    let (lo, hi) = ((mu - t * sigma).exp(), (mu + t * sigma).exp());
    assert!(d.iter().all(|&x| (lo..=hi).contains(&x)));
    let (dist, n) = ks(&d, |_| 1.0, lognormal_cdf(mu, sigma, lo, hi));
    assert_eq!(n.round() as usize, N);
    eprintln!("by number: KS {dist:.5}, 99% critical {:.5}", critical(n));
    assert!(dist < critical(n), "KS distance {dist} >= {}", critical(n));
}

#[test]
fn lognormal_by_volume_matches_its_volume_cdf() {
    // A measured powder: d10, d50, d90 of the volume distribution, lognormal through
    // them (σ from d10 and d90, d50 their geometric mean).
    let (d10, d90, t) = (30e-6f64, 75e-6f64, 3.0);
    let d50 = (d10 * d90).sqrt();
    let (_, d) = drawn(&format!(
        "distribution = \"lognormal\"\nweighting = \"volume\"\nd10 = {d10:e}\nd50 = {d50:e}\nd90 = {d90:e}\ntruncation_sigmas = {t}"
    ));
    let sigma = (d90 / d10).ln() / (2.0 * 1.2815515655446004);
    let mu_v = d50.ln();
    let (lo, hi) = ((mu_v - t * sigma).exp(), (mu_v + t * sigma).exp());
    // Weighted by volume, the sample is the volume distribution.
    let (dist, n) = ks(&d, |x| x * x * x, lognormal_cdf(mu_v, sigma, lo, hi));
    assert!(n > 1e4, "effective sample {n}");
    eprintln!(
        "by volume: KS {dist:.5}, 99% critical {:.5} (n_eff {n:.0})",
        critical(n)
    );
    assert!(
        dist < critical(n),
        "volume KS distance {dist} >= {} (n_eff {n:.0})",
        critical(n)
    );
    // Counted by number it is not: the number median lies exp(3σ²) below (Hatch–Choate),
    // and the number-weighted test against the volume cdf fails by far.
    let (by_number, _) = ks(&d, |_| 1.0, lognormal_cdf(mu_v, sigma, lo, hi));
    assert!(by_number > 20.0 * critical(N as f64), "{by_number}");
}

#[test]
fn realised_quantiles_are_the_targets_within_the_sampling_error() {
    let (d10, d50, d90) = (30e-6f64, 47.4e-6f64, 75e-6f64);
    let (scene, d) = drawn(&format!(
        "distribution = \"lognormal\"\nweighting = \"volume\"\nd10 = {d10:e}\nd50 = {d50:e}\nd90 = {d90:e}\ntruncation_sigmas = 4"
    ));
    let r = psd::realised(&Alone, &d).unwrap().volume_weighted;
    // The sampling error of a volume quantile at n_eff ~ 2·10⁴ is a few tenths of a
    // percent; the fit's own d50 differs from the given by < 0.1%.
    for (got, want) in [(r.d10_m, d10), (r.d50_m, d50), (r.d90_m, d90)] {
        assert!((got / want - 1.0).abs() < 0.01, "{got:e} vs {want:e}");
    }
    // The scene's mean is the number mean of what it draws.
    let mean = d.iter().sum::<f64>() / N as f64;
    assert!((scene.particles.mean_diameter / mean - 1.0).abs() < 0.005);
}
