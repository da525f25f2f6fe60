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
    let d = diameters(&p.distribution, p.mean_diameter, p.count, scene.run.seed);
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

/// A measured table's cumulative fraction at d: linear between its rows [d, F], cut to
/// [lo, hi] and renormalised there (the reading of a table the docs state).
fn table_cdf(rows: &[[f64; 2]], lo: f64, hi: f64) -> impl Fn(f64) -> f64 + '_ {
    let at = move |d: f64| {
        if d <= rows[0][0] {
            return 0.0;
        }
        for w in rows.windows(2) {
            let ([d0, f0], [d1, f1]) = (w[0], w[1]);
            if d <= d1 {
                return f0 + (f1 - f0) * (d - d0) / (d1 - d0);
            }
        }
        1.0
    };
    let (a, b) = (at(lo), at(hi));
    move |d: f64| ((at(d.clamp(lo, hi)) - a) / (b - a)).clamp(0.0, 1.0)
}

/// A table in the form a laser-diffraction instrument exports: percent by volume below
/// each size. The numbers are made up for the test, wide and skewed like a sieved
/// 15-53 µm metal powder.
const TABLE: [[f64; 2]; 9] = [
    [10e-6, 0.0],
    [15e-6, 2.0],
    [20e-6, 9.0],
    [25e-6, 24.0],
    [32e-6, 50.0],
    [38e-6, 70.0],
    [45e-6, 86.0],
    [53e-6, 97.0],
    [63e-6, 100.0],
];

fn table_text(weighting: &str, cut: &str) -> String {
    let rows: Vec<String> = TABLE
        .iter()
        .map(|r| format!("[{:e}, {}]", r[0], r[1] / 100.0))
        .collect();
    format!(
        "distribution = \"table\"\nweighting = \"{weighting}\"\ntable = [{}]\n{cut}",
        rows.join(", ")
    )
}

fn fractions() -> Vec<[f64; 2]> {
    TABLE.iter().map(|r| [r[0], r[1] / 100.0]).collect()
}

#[test]
fn table_by_number_matches_its_cdf() {
    let (_, d) = drawn(&table_text("number", ""));
    let rows = fractions();
    let (dist, n) = ks(&d, |_| 1.0, table_cdf(&rows, 10e-6, 63e-6));
    eprintln!(
        "table by number: KS {dist:.5}, 99% critical {:.5}",
        critical(n)
    );
    assert!(dist < critical(n), "KS distance {dist} >= {}", critical(n));
}

#[test]
fn table_by_volume_matches_its_volume_cdf_also_truncated() {
    for (cut, lo, hi) in [
        ("", 10e-6, 63e-6),
        ("min_diameter = 15e-6\nmax_diameter = 53e-6", 15e-6, 53e-6),
    ] {
        let (_, d) = drawn(&table_text("volume", cut));
        assert!(d.iter().all(|&x| (lo..=hi).contains(&x)), "{cut}");
        let rows = fractions();
        let (dist, n) = ks(&d, |x| x * x * x, table_cdf(&rows, lo, hi));
        eprintln!(
            "table by volume ({}): KS {dist:.5}, 99% critical {:.5} (n_eff {n:.0})",
            if cut.is_empty() { "whole" } else { "cut" },
            critical(n)
        );
        assert!(n > 1e4, "effective sample {n}");
        assert!(dist < critical(n), "KS {dist} >= {} ({cut})", critical(n));
        // Drawn as if the volume fractions were number fractions, the sample would pass
        // a number test against the table: it does not, by far.
        let (by_number, _) = ks(&d, |_| 1.0, table_cdf(&rows, lo, hi));
        assert!(by_number > 20.0 * critical(N as f64), "{by_number}");
    }
}

#[test]
fn a_table_by_class_is_its_cumulative_differenced() {
    let rows = fractions();
    let classes: Vec<String> = std::iter::once(format!("[{:e}, 0.0]", rows[0][0]))
        .chain(
            rows.windows(2)
                .map(|w| format!("[{:e}, {}]", w[1][0], w[1][1] - w[0][1])),
        )
        .collect();
    let (_, by_class) = drawn(&format!(
        "distribution = \"table\"\nweighting = \"volume\"\ntable_fraction = \"class\"\ntable = [{}]",
        classes.join(", ")
    ));
    let (_, cumulative) = drawn(&table_text("volume", ""));
    // The same classes to rounding in the differences: the same spheres to 1e-12.
    for (a, b) in by_class.iter().zip(&cumulative) {
        assert!((a / b - 1.0).abs() < 1e-9, "{a:e} vs {b:e}");
    }
}

#[test]
fn a_table_file_is_read_into_the_config_and_a_stored_config_needs_no_file() {
    let dir = std::env::temp_dir().join(format!("granpack-table-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("powders")).unwrap();
    let csv = dir.join("powders/measured.csv");
    let mut text = String::from("# exported by an instrument\ndiameter_um,percent\n");
    for r in TABLE {
        text += &format!("{}, {}\n", r[0] * 1e6, r[1]);
    }
    std::fs::write(&csv, text).unwrap();
    let cfg = dir.join("scene.toml");
    std::fs::write(
        &cfg,
        format!("[particles]\ncount = {N}\ndistribution = \"table\"\nweighting = \"volume\"\ntable_file = \"powders/measured.csv\"\n[box]\nsize = [1e-2, 1e-2, 1e-2]\n"),
    )
    .unwrap();
    let loaded = granpack::config::load(cfg.to_str().unwrap(), &[]).unwrap();
    let from_file = Scene::new(&loaded).unwrap();
    std::fs::remove_file(&csv).unwrap();
    // The effective config carries the rows: read again without the file, the same scene.
    let stored = Scene::new(&from_text(&loaded.text, "stored", &[]).unwrap()).unwrap();
    let (_, inline) = drawn(&table_text("volume", ""));
    for s in [&from_file, &stored] {
        let p = &s.particles;
        let d = diameters(&p.distribution, p.mean_diameter, p.count, s.run.seed);
        // µm and percent converted: the rows of the inline table to the last bits or one.
        for (a, b) in d.iter().zip(&inline) {
            assert!((a / b - 1.0).abs() < 1e-12, "{a:e} vs {b:e}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
