//! What a size distribution given in closed form implies, whatever its shape: the
//! fractions below a diameter by number and by volume, its quantiles and moments. The
//! lognormal ([`super::lognormal`]) and the table ([`super::size_table`]) give these;
//! `granpack check` and the tests read the target through this trait.

pub trait SizeLaw {
    /// The fraction of the spheres (`volume`: of their volume) with a diameter <= d.
    fn cdf(&self, d: f64, volume: bool) -> f64;

    /// E[d^k] by number (k = 1: the number mean; 3: 6/π × the mean volume).
    fn moment(&self, k: i32) -> f64;

    /// The smallest and the largest diameter drawn (m).
    fn bounds(&self) -> (f64, f64);

    /// The diameter below which the fraction `p` of the spheres (`volume`: of their
    /// volume) lies (bisection in ln d to the last bits).
    fn quantile(&self, p: f64, volume: bool) -> f64 {
        let (lo, hi) = self.bounds();
        let (mut a, mut b) = (lo.ln(), hi.ln());
        for _ in 0..200 {
            let m = 0.5 * (a + b);
            if m <= a || m >= b {
                break;
            }
            if self.cdf(m.exp(), volume) < p {
                a = m;
            } else {
                b = m;
            }
        }
        (0.5 * (a + b)).exp()
    }

    /// The volume-weighted mean diameter D[4,3] = E[d⁴] / E[d³].
    fn volume_mean(&self) -> f64 {
        self.moment(4) / self.moment(3)
    }
}
