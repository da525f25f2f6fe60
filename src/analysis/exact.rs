//! Exact, order-independent summation of `f64` values, mergeable across MPI ranks.
//!
//! This module owns [`ExactSum`]: a sum whose result does not depend on the order of the
//! additions nor on how the values are split among ranks, so a reduction over particles
//! gives the same bits on any number of ranks. It is a fixed-point long accumulator
//! (Kulisch) covering the whole `f64` range: every finite double is an integer multiple of
//! 2^-1074 below 2^1024, so it is held exactly as signed 32-bit digits in `i64` words, each
//! addition touching at most three words. Integer addition is associative, so partial
//! accumulators merge exactly, across ranks by an element-wise `i64` sum of
//! [`ExactSum::words`] (an MPI `SUM` reduction). The exact total is rounded once, to
//! nearest with ties to even, by [`ExactSum::value`]; results in the subnormal range are
//! exact (a sum of multiples of 2^-1074 below 2^-1021 is representable), so there is no
//! double rounding anywhere.
//!
//! Non-finite inputs follow IEEE: a NaN, or both +inf and -inf, make the value NaN; +inf
//! (or -inf) alone makes it +inf (-inf). Finite sums are exact, so an intermediate that
//! would overflow a running `f64` sum does not: `MAX + MAX - MAX` is `MAX`. A zero result
//! is +0.0, whatever the signs of the zeros added.
//!
//! Limits: an element-wise reduction may add up to 2^30 word arrays; the signed top word
//! (multiples of 2^1024) would overflow only after about 2^62 additions of values near
//! `MAX`. Cost: one [`ExactSum::add`] is a few integer operations and three `i64` adds,
//! measured 4.7 ns on random values of mixed magnitude (a plain `f64` sum: 1 ns); the
//! words are 68 × 8 bytes, so a reduction per quantity is one small `MPI_Allreduce`.

/// Bits per digit; a word holds one digit plus the headroom for unnormalized additions.
const DIGIT_BITS: u32 = 32;
const DIGIT_MASK: i64 = (1 << DIGIT_BITS) - 1;
/// Bit offset of 2^-1074 (the smallest subnormal, the unit of every `f64`) above the unit
/// of word 0, 2^-1088: word boundaries fall on multiples of 32 bits.
const SUBNORMAL_SHIFT: u32 = 14;
/// Digit words. Finite doubles (< 2^1024 = 2^(32·66 - 1088)) fill words 0..=65; the top
/// word, 66, is the signed multiple of 2^1024: it carries the sign and sums beyond `MAX`.
const DIGITS: usize = 67;
const TOP: usize = DIGITS - 1;
/// Index, in [`ExactSum::words`], of the word recording non-finite inputs.
const FLAG: usize = DIGITS;
const WORDS: usize = DIGITS + 1;
/// The flag word holds "+inf seen" in bits 0..=30 and "-inf seen" from bit 31 as 0/1
/// counts, so that an element-wise sum of up to 2^30 flag words keeps both apart.
const FLAG_SHIFT: u32 = 31;
const FLAG_LOW: i64 = (1 << FLAG_SHIFT) - 1;
/// Adds between carry normalizations. One add puts less than 2^32 into a word and a
/// normalized word is below 2^32, so words stay below 2^62 + 2^32: no `i64` overflow.
const NORMALIZE_EVERY: u32 = 1 << 30;
const INF_BITS: u64 = 0x7ff0_0000_0000_0000;
const SIGNIFICAND_BITS: u32 = 53;

/// Exact sum of `f64` values (see the module documentation).
///
/// Equality is equality of the exact sums (and of the non-finite state), however they were
/// accumulated.
#[derive(Clone, Debug)]
pub struct ExactSum {
    /// Word k holds a signed digit of weight 2^(32k - 1088), not necessarily in [0, 2^32).
    digits: [i64; DIGITS],
    /// Adds since the last normalization.
    pending: u32,
    /// +inf was added, or a NaN (recorded as both infinities: IEEE gives NaN for either).
    pos_inf: bool,
    /// -inf was added, or a NaN.
    neg_inf: bool,
}

impl Default for ExactSum {
    fn default() -> Self {
        Self::new()
    }
}

impl PartialEq for ExactSum {
    fn eq(&self, other: &Self) -> bool {
        // The normalized words are a unique representation of the exact sum.
        self.words() == other.words()
    }
}

impl Eq for ExactSum {}

impl ExactSum {
    /// Length of [`ExactSum::words`]: 67 digit words and one non-finite flag word.
    pub const LIMBS: usize = WORDS;

    /// The empty sum, zero.
    pub fn new() -> Self {
        ExactSum {
            digits: [0; DIGITS],
            pending: 0,
            pos_inf: false,
            neg_inf: false,
        }
    }

    /// Adds `x` exactly. NaN and infinities set the non-finite state instead (see
    /// [`ExactSum::value`]).
    #[inline]
    pub fn add(&mut self, x: f64) {
        self.add_normalizing_every::<NORMALIZE_EVERY>(x);
    }

    /// [`ExactSum::add`] with the normalization interval as a parameter, so that tests can
    /// exercise the carry path without 2^30 additions.
    #[inline]
    fn add_normalizing_every<const LIMIT: u32>(&mut self, x: f64) {
        let bits = x.to_bits();
        let biased = ((bits >> 52) & 0x7ff) as u32;
        if biased == 0x7ff {
            self.add_non_finite(x);
            return;
        }
        // x = significand · 2^(max(biased, 1) - 1075): subnormals (biased 0) have the
        // exponent of biased 1 and no hidden bit.
        let normal = u32::from(biased != 0);
        let significand = (bits & ((1 << 52) - 1)) | (u64::from(normal) << 52);
        // Bit position of the significand's bit 0 above 2^-1088: at most 2059, so the
        // shifted significand (< 2^85) lies in words word..word + 3 ≤ 67.
        let pos = biased + (1 - normal) - 1 + SUBNORMAL_SHIFT;
        let word = (pos / DIGIT_BITS) as usize;
        let wide = u128::from(significand) << (pos % DIGIT_BITS);
        // Branch-free negation: (c ^ -1) + 1 = -c.
        let mask = -((bits >> 63) as i64);
        let digits = &mut self.digits[word..word + 3];
        for (k, d) in digits.iter_mut().enumerate() {
            let chunk = i64::from((wide >> (DIGIT_BITS * k as u32)) as u32);
            *d += (chunk ^ mask) - mask;
        }
        self.pending += 1;
        if self.pending >= LIMIT {
            self.normalize();
        }
    }

    /// x is ±inf or NaN; a NaN sets both infinities.
    #[cold]
    fn add_non_finite(&mut self, x: f64) {
        self.pos_inf |= x.is_nan() || x > 0.0;
        self.neg_inf |= x.is_nan() || x < 0.0;
    }

    /// Carry propagation: words 0..TOP into [0, 2^32), the rest into the signed top word.
    /// Accepts words up to 2^62 (an element-wise sum of 2^30 normalized arrays).
    #[inline(never)]
    fn normalize(&mut self) {
        let mut carry = 0i64;
        for d in &mut self.digits[..TOP] {
            let v = *d + carry;
            carry = v >> DIGIT_BITS; // floor division: the remainder is nonnegative
            *d = v & DIGIT_MASK;
        }
        self.digits[TOP] += carry;
        self.pending = 0;
    }

    /// Adds the exact sum (and non-finite state) of `other` to `self`.
    pub fn merge(&mut self, other: &ExactSum) {
        // Normalized words (< 2^32) plus unnormalized ones (< 2^62 + 2^32) fit an i64.
        self.normalize();
        for (d, o) in self.digits.iter_mut().zip(&other.digits) {
            *d += o;
        }
        self.normalize();
        self.pos_inf |= other.pos_inf;
        self.neg_inf |= other.neg_inf;
    }

    /// The exact sum rounded to nearest, ties to even: ±inf if it rounds beyond `MAX`,
    /// +0.0 if it is zero. NaN if a NaN, or both +inf and -inf, were added; ±inf if only
    /// that infinity was.
    pub fn value(&self) -> f64 {
        match (self.pos_inf, self.neg_inf) {
            (true, true) => return f64::NAN,
            (true, false) => return f64::INFINITY,
            (false, true) => return f64::NEG_INFINITY,
            (false, false) => {}
        }
        let mut m = self.clone();
        m.normalize();
        // Canonical: words below the top are nonnegative, so the sign is the top word's.
        let negative = m.digits[TOP] < 0;
        if negative {
            for d in &mut m.digits {
                *d = -*d;
            }
            m.normalize();
        }
        f64::from_bits(rounded_magnitude_bits(&m.digits) | (u64::from(negative) << 63))
    }

    /// The words to reduce across ranks by an element-wise `i64` sum (MPI `SUM`); the
    /// result goes to [`ExactSum::from_words`]. Normalized, so up to 2^30 such arrays can
    /// be added without overflow. The last word records non-finite inputs.
    pub fn words(&self) -> [i64; WORDS] {
        let mut m = self.clone();
        m.normalize();
        let mut w = [0; WORDS];
        w[..DIGITS].copy_from_slice(&m.digits);
        w[FLAG] = i64::from(self.pos_inf) | (i64::from(self.neg_inf) << FLAG_SHIFT);
        w
    }

    /// The accumulator whose words are `w`: the output of [`ExactSum::words`] or the
    /// element-wise sum of up to 2^30 of them, which is the exact sum of their sums.
    ///
    /// # Panics
    /// If `w.len()` is not [`ExactSum::LIMBS`].
    pub fn from_words(w: &[i64]) -> ExactSum {
        assert_eq!(
            w.len(),
            WORDS,
            "ExactSum::from_words needs {WORDS} words (ExactSum::LIMBS)"
        );
        let mut digits = [0; DIGITS];
        digits.copy_from_slice(&w[..DIGITS]);
        let mut s = ExactSum {
            digits,
            pending: 0,
            pos_inf: w[FLAG] & FLAG_LOW != 0,
            neg_inf: w[FLAG] >> FLAG_SHIFT != 0,
        };
        // Summed words may be near 2^62: normalize before further adds.
        s.normalize();
        s
    }

    /// The exact sum of `values`, rounded once (as [`ExactSum::value`]).
    pub fn of(values: impl IntoIterator<Item = f64>) -> f64 {
        let mut s = ExactSum::new();
        for x in values {
            s.add(x);
        }
        s.value()
    }
}

/// Bits of the double nearest (ties to even) to the nonnegative canonical `digits`.
fn rounded_magnitude_bits(d: &[i64; DIGITS]) -> u64 {
    if d[TOP] != 0 {
        return INF_BITS; // ≥ 2^1024
    }
    let Some(top) = d[..TOP].iter().rposition(|&w| w != 0) else {
        return 0;
    };
    // A 96-bit window of the three highest words, with bit 0 at 2^(base - 1088).
    let t = top.max(2);
    let base = DIGIT_BITS * (t as u32 - 2);
    let mut window = (d[t] as u128) << 64 | (d[t - 1] as u128) << 32 | d[t - 2] as u128;
    let len = 128 - window.leading_zeros();
    if base == 0 && len <= SIGNIFICAND_BITS + SUBNORMAL_SHIFT {
        // Below 2^-1021 the sum is exact: a count n < 2^53 of 2^-1074 units, and the
        // double with bits n is n · 2^-1074 (a subnormal, or exponent field 1).
        return (window >> SUBNORMAL_SHIFT) as u64;
    }
    // Otherwise the leading word is within the window (len ≥ 65 when base > 0), so at
    // least 12 bits lie below the 53 kept: bit 0 can carry the sticky OR of the lower
    // words without touching the rounding bit.
    if d[..t - 2].iter().any(|&w| w != 0) {
        window |= 1;
    }
    let shift = len - SIGNIFICAND_BITS;
    let q = (window >> shift) as u64;
    let rest = window & ((1 << shift) - 1);
    let half = 1u128 << (shift - 1);
    let q = q + u64::from(rest > half || (rest == half && q & 1 == 1));
    // |sum| = q · 2^(s - 1074) with q in [2^52, 2^53]: the biased exponent is s + 1, so the
    // bits are (s << 52) + q (hidden bit included); a rounding carry (q = 2^53) moves into
    // the exponent field by itself, and a field of 2047 or more is an overflow to inf.
    let s = u64::from(base + shift - SUBNORMAL_SHIFT);
    ((s << 52) + q).min(INF_BITS)
}

#[cfg(test)]
mod tests;
