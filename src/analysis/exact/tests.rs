//! ExactSum against an exact integer reference (i128 sums rounded once), and its invariance
//! to the order and the split of the additions.

use super::*;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};

/// 2^e for a normal exponent, built from its bits (exact, unlike a library call that
/// might not be).
fn pow2(e: i32) -> f64 {
    assert!((-1022..=1023).contains(&e));
    f64::from_bits(((e + 1023) as u64) << 52)
}

/// A random n · 2^e with |n| < 2^53 of random bit length, e ≥ -60 and |x| < 2^52, and
/// its value in units of 2^-60 as an exact integer.
fn random_fixed_point(rng: &mut StdRng) -> (f64, i128) {
    let bits = rng.gen_range(1..=53u32);
    let n = (rng.gen::<u64>() >> (64 - bits)) as i64;
    let n = if rng.gen() { -n } else { n };
    let e = rng.gen_range(-60..=52 - bits as i32);
    (n as f64 * pow2(e), i128::from(n) << (e + 60))
}

/// Reference: the exact integer sum rounded by `i128 as f64` (round to nearest, ties
/// to even, in Rust), then scaled by 2^-60 (exact: the result is 0 or ≥ 2^-60).
fn reference(units: &[i128]) -> f64 {
    let total = units.iter().fold(0i128, |a, &u| a.checked_add(u).unwrap());
    total as f64 * pow2(-60)
}

fn sum_bits(values: &[f64]) -> u64 {
    ExactSum::of(values.iter().copied()).to_bits()
}

#[test]
fn matches_exact_integer_reference() {
    // Fails if a digit is misplaced (wrong exponent or shift), a carry or borrow is lost,
    // the sticky bit from words below the window is dropped, or rounding is not to
    // nearest-even: each would differ from the integer reference in some trial. Short
    // sums (2–6 values) hit exact ties and near-ties often; long ones with removed
    // pairs give heavy cancellation down to a few low bits.
    let mut rng = StdRng::seed_from_u64(1);
    for trial in 0..20_000 {
        let count = if trial < 19_950 {
            rng.gen_range(2..=6)
        } else {
            4000
        };
        let (mut xs, mut units): (Vec<f64>, Vec<i128>) =
            (0..count).map(|_| random_fixed_point(&mut rng)).unzip();
        if trial % 2 == 1 && count > 6 {
            // Cancel all but a few values exactly, interleaved at random.
            let mut pairs: Vec<(f64, i128)> =
                xs.iter().zip(&units).map(|(&x, &u)| (x, u)).collect();
            for i in 3..count {
                pairs.push((-xs[i], -units[i]));
            }
            pairs.shuffle(&mut rng);
            (xs, units) = pairs.into_iter().unzip();
        }
        assert_eq!(
            sum_bits(&xs),
            reference(&units).to_bits(),
            "trial {trial}: {xs:?}"
        );
    }
}

#[test]
fn classic_cancellation() {
    // Fails if low-order parts are lost when a huge term cancels (what a running f64
    // sum does) or if the final rounding is not of the exact total.
    assert_eq!(ExactSum::of([1e100, 1.0, -1e100]), 1.0);
    assert_eq!(ExactSum::of([1.0, 1e-300, -1.0]), 1e-300);
    // Ten copies of the double 0.1 = m · 2^e: the exact 10 m in integers, rounded by
    // `u128 as f64` (nearest-even) and scaled exactly.
    let bits = 0.1f64.to_bits();
    let m = u128::from((bits & ((1 << 52) - 1)) | (1 << 52));
    let e = ((bits >> 52) & 0x7ff) as i32 - 1075;
    let expected = (10 * m) as f64 * pow2(e);
    let got = ExactSum::of([0.1; 10]);
    assert_eq!(got.to_bits(), expected.to_bits());
    assert_eq!(got, 1.0);
    assert_ne!((0..10).map(|_| 0.1).sum::<f64>(), got, "naive sum differs");
}

#[test]
fn independent_of_order_and_of_split() {
    // Fails if the result depends on the order of additions, if words() of partial
    // sums do not add element-wise (MPI SUM) to the words of the whole, or if merge
    // differs from one accumulator.
    let mut rng = StdRng::seed_from_u64(2);
    let mut xs: Vec<f64> = (0..100_000)
        .map(|_| {
            let x = 10f64.powf(rng.gen_range(-20.0..20.0));
            if rng.gen() {
                -x
            } else {
                x
            }
        })
        .collect();
    let mut whole = ExactSum::new();
    xs.iter().for_each(|&x| whole.add(x));
    let bits = whole.value().to_bits();
    let words = whole.words();
    // Sanity against a plain sum: the result is not garbage.
    let naive: f64 = xs.iter().sum();
    let scale: f64 = xs.iter().map(|x| x.abs()).sum();
    assert!((whole.value() - naive).abs() <= 1e-10 * scale);
    for _ in 0..4 {
        xs.shuffle(&mut rng);
        assert_eq!(sum_bits(&xs), bits);
        let mut s = ExactSum::new();
        xs.iter().for_each(|&x| s.add(x));
        assert_eq!(s.words(), words);
        for parts in [1, 2, 3, 7] {
            let mut cuts: Vec<usize> = (1..parts).map(|_| rng.gen_range(0..=xs.len())).collect();
            cuts.push(0);
            cuts.push(xs.len());
            cuts.sort_unstable();
            let mut reduced = [0i64; ExactSum::LIMBS];
            let mut merged = ExactSum::new();
            for c in cuts.windows(2) {
                let mut part = ExactSum::new();
                xs[c[0]..c[1]].iter().for_each(|&x| part.add(x));
                for (r, w) in reduced.iter_mut().zip(part.words()) {
                    *r += w;
                }
                merged.merge(&part);
            }
            let from = ExactSum::from_words(&reduced);
            assert_eq!(from.value().to_bits(), bits, "{parts} parts");
            assert_eq!(from.words(), words);
            assert_eq!(from, whole);
            assert_eq!(merged, whole);
        }
    }
}

#[test]
fn ties_round_to_even() {
    // Fails if a tie rounds away from even, or if a sticky bit far below the window
    // (2^-1074 against 1.0) is ignored and a near-tie is taken for a tie.
    let e = f64::EPSILON; // 2^-52
    assert_eq!(ExactSum::of([1.0, e / 2.0]), 1.0);
    assert_eq!(ExactSum::of([1.0, e, e / 2.0]), 1.0 + 2.0 * e);
    assert_eq!(ExactSum::of([1.0, e / 2.0, 5e-324]), 1.0 + e);
    assert_eq!(ExactSum::of([1.0, e / 2.0, -5e-324]), 1.0);
    assert_eq!(ExactSum::of([1.0, e, e / 2.0, -5e-324]), 1.0 + e);
    assert_eq!(ExactSum::of([-1.0, -e / 2.0]), -1.0);
    assert_eq!(ExactSum::of([-1.0, -e / 2.0, -5e-324]), -(1.0 + e));
    // Half an ulp above MAX (ulp 2^971) is a tie; MAX's significand is odd, so it
    // rounds up to 2^1024: overflow.
    assert_eq!(ExactSum::of([f64::MAX, pow2(970)]), f64::INFINITY);
    assert_eq!(ExactSum::of([f64::MAX, pow2(970), -5e-324]), f64::MAX);
    assert_eq!(ExactSum::of([-f64::MAX, -pow2(970)]), f64::NEG_INFINITY);
}

#[test]
fn extremes() {
    // Fails if the top word (sums beyond MAX) is missing, if subnormals are misplaced
    // or double-rounded, at the normal/subnormal boundary, or if zero is -0.0.
    let max = f64::MAX;
    assert_eq!(ExactSum::of([max, max]), f64::INFINITY);
    assert_eq!(ExactSum::of([max, max, -max]), max);
    assert_eq!(ExactSum::of([-max, -max, max]), -max);
    assert_eq!(ExactSum::of([-max, -max]), f64::NEG_INFINITY);
    assert_eq!(ExactSum::of([5e-324; 3]).to_bits(), 3);
    assert_eq!(ExactSum::of([5e-324; 3]), 1.5e-323);
    assert_eq!(ExactSum::of([-5e-324, 1e-323]), 5e-324);
    let largest_subnormal = f64::from_bits((1 << 52) - 1);
    assert_eq!(ExactSum::of([largest_subnormal, 5e-324]), f64::MIN_POSITIVE);
    assert_eq!(
        ExactSum::of([f64::MIN_POSITIVE, -5e-324]),
        largest_subnormal
    );
    // Many subnormals summing into the normal range: the IEEE product rounds the same
    // exact value once.
    assert_eq!(
        ExactSum::of(std::iter::repeat_n(largest_subnormal, 1000)),
        1000.0 * largest_subnormal
    );
    assert_eq!(ExactSum::of([max, 5e-324, -max]), 5e-324);
    // Zero is +0.0.
    assert_eq!(ExactSum::new().value().to_bits(), 0);
    assert_eq!(ExactSum::of([-0.0]).to_bits(), 0);
    assert_eq!(ExactSum::of([-0.0, -0.0]).to_bits(), 0);
    assert_eq!(ExactSum::of([1.5, -1.5]).to_bits(), 0);
    assert_eq!(ExactSum::of([-max, max]).to_bits(), 0);
}

#[test]
fn non_finite_inputs() {
    // Fails if NaN or infinities are silently dropped or summed as garbage, or if the
    // flag is lost through words()/from_words() and the element-wise reduction.
    assert!(ExactSum::of([1.0, f64::NAN, 2.0]).is_nan());
    assert_eq!(ExactSum::of([1.0, f64::INFINITY]), f64::INFINITY);
    assert_eq!(ExactSum::of([f64::NEG_INFINITY, 1.0]), f64::NEG_INFINITY);
    assert!(ExactSum::of([f64::INFINITY, f64::NEG_INFINITY]).is_nan());
    assert!(ExactSum::of([-f64::NAN]).is_nan());
    let with = |x: f64| {
        let mut s = ExactSum::new();
        s.add(3.0);
        s.add(x);
        s.words()
    };
    let reduce = |ws: &[[i64; ExactSum::LIMBS]]| {
        let mut r = [0i64; ExactSum::LIMBS];
        for w in ws {
            for (a, b) in r.iter_mut().zip(w) {
                *a += b;
            }
        }
        ExactSum::from_words(&r).value()
    };
    let finite = with(1.0);
    let pos = with(f64::INFINITY);
    let neg = with(f64::NEG_INFINITY);
    let nan = with(f64::NAN);
    assert_eq!(reduce(&[finite, finite]), 8.0);
    assert_eq!(reduce(&[finite, pos, pos, finite]), f64::INFINITY);
    assert_eq!(reduce(&[neg, finite, neg]), f64::NEG_INFINITY);
    assert!(reduce(&[pos, finite, neg]).is_nan());
    assert!(reduce(&[finite, nan]).is_nan());
    // Many ranks with the same infinity: the count must not spill into the other field.
    assert_eq!(reduce(&vec![pos; 1000]), f64::INFINITY);
    let mut s = ExactSum::new();
    s.add(1.0);
    s.merge(&ExactSum::from_words(&pos));
    assert_eq!(s.value(), f64::INFINITY);
}

/// (2^53 - 1) · 2^-21: its significand lands at bit 11 of a word, so two of its three
/// digits are near u32::MAX (0xFFFF_F800, 0xFFFF_FFFF): the largest per-add load.
const HEAVY: f64 = 4294967295.9999995;
/// HEAVY in units of 2^-53.
const HEAVY_UNITS: i128 = ((1 << 53) - 1) << 32;

/// Reference for cx copies of HEAVY and cy of -(2^53 - 1) · 2^-53 (whose digits borrow
/// from HEAVY's): exact in i128 units of 2^-53, rounded by `as f64`.
fn heavy_reference(cx: i128, cy: i128) -> f64 {
    (cx * HEAVY_UNITS - cy * ((1 << 53) - 1)) as f64 * pow2(-53)
}

fn heavy_sum<const LIMIT: u32>(cx: u32, cy: u32) -> ExactSum {
    let light = -(((1u64 << 53) - 1) as f64) * pow2(-53);
    let mut s = ExactSum::new();
    for i in 0..cx.max(cy) {
        if i < cx {
            s.add_normalizing_every::<LIMIT>(HEAVY);
        }
        if i < cy {
            s.add_normalizing_every::<LIMIT>(light);
        }
    }
    s
}

#[test]
fn carries_survive_normalization() {
    // Fails if the normalization (run every 1, 2, 7 or 1000 adds here instead of every
    // 2^30) loses or misplaces a carry or borrow, or leaves words that a later add
    // pushes wrong: the value after a million near-maximal digit loads would differ
    // from the exact reference, and the words from different intervals would differ.
    assert_eq!(HEAVY, ((1u64 << 53) - 1) as f64 * pow2(-21));
    let (cx, cy) = (1_000_000, 700_001);
    let expected = heavy_reference(cx.into(), cy.into());
    let reference = heavy_sum::<NORMALIZE_EVERY>(cx, cy);
    assert_eq!(reference.value().to_bits(), expected.to_bits());
    for s in [
        heavy_sum::<1>(cx, cy),
        heavy_sum::<2>(cx, cy),
        heavy_sum::<7>(cx, cy),
        heavy_sum::<1000>(cx, cy),
    ] {
        assert_eq!(s.value().to_bits(), expected.to_bits());
        assert_eq!(s.words(), reference.words());
    }
    // Unnormalized words near 2^50 go through words() and from_words().
    let round_trip = ExactSum::from_words(&reference.words());
    assert_eq!(round_trip.value().to_bits(), expected.to_bits());
    assert_eq!(round_trip, reference);
}

#[test]
#[ignore = "2^31 additions, a few seconds in release"]
fn production_interval_does_not_overflow() {
    // Fails if NORMALIZE_EVERY is too large for i64 words: 2^31 + 3 near-maximal loads
    // cross the interval twice; an overflow wraps (release) or panics (debug).
    let n = (1u32 << 31) + 3;
    let s = heavy_sum::<NORMALIZE_EVERY>(n, 0);
    assert_eq!(s.value().to_bits(), heavy_reference(n.into(), 0).to_bits());
}

#[test]
fn quick_random_adds_are_exact() {
    // Fails if the add path used in bulk (the benchmarked one) disagrees with the
    // integer reference on a long random sum.
    let mut rng = StdRng::seed_from_u64(3);
    let (xs, units): (Vec<f64>, Vec<i128>) =
        (0..50_000).map(|_| random_fixed_point(&mut rng)).unzip();
    assert_eq!(sum_bits(&xs), reference(&units).to_bits());
}

#[test]
#[ignore = "timing; run with --release --ignored --nocapture"]
fn bench_add() {
    let mut rng = StdRng::seed_from_u64(4);
    let xs: Vec<f64> = (0..10_000_000)
        .map(|_| {
            let x = 10f64.powf(rng.gen_range(-20.0..20.0));
            if rng.gen() {
                -x
            } else {
                x
            }
        })
        .collect();
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let start = std::time::Instant::now();
        let mut s = ExactSum::new();
        for &x in std::hint::black_box(&xs) {
            s.add(x);
        }
        std::hint::black_box(&s);
        best = best.min(start.elapsed().as_secs_f64());
    }
    let start = std::time::Instant::now();
    let naive: f64 = std::hint::black_box(&xs).iter().sum();
    std::hint::black_box(naive);
    let plain = start.elapsed().as_secs_f64();
    println!(
        "ExactSum::add: {:.2} ns per add (plain f64 sum {:.2} ns)",
        best / xs.len() as f64 * 1e9,
        plain / xs.len() as f64 * 1e9
    );
}
