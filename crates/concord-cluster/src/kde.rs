//! One-dimensional kernel density estimation, evaluated at points or on a [`Grid`].
//!
//! The estimate is `p(x) = (1 / h) sum_i w_i K((x - x_i) / h)` with weights normalised to
//! sum to 1 and a kernel `K` that integrates to 1. Kernels follow scikit-learn's
//! `KernelDensity`, including its strict support `|x - x_i| < h` for the compact ones.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};
use std::ops::Range;

use crate::ClusterError;

/// The Gaussian is summed over `|x - x_i| < GAUSSIAN_CUTOFF * h`. Each omitted term is
/// below `exp(-9^2 / 2) = 2.6e-18` of the kernel's peak, so the evaluated density is low by
/// less than `1.1e-18 / h` in absolute terms.
pub const GAUSSIAN_CUTOFF: f64 = 9.0;

/// A smoothing kernel, written at unit bandwidth as a density in `u`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Kernel {
    /// `exp(-u^2 / 2) / sqrt(2 pi)`.
    Gaussian,
    /// `(pi / 4) cos(pi u / 2)` on `|u| < 1`: scikit-learn's cosine kernel, the thesis'
    /// choice for Option Class labels.
    #[default]
    Cosine,
    /// `(3 / 4) (1 - u^2)` on `|u| < 1`.
    Epanechnikov,
    /// `1 / 2` on `|u| < 1`.
    Tophat,
}

impl Kernel {
    /// `K(u)` at unit bandwidth.
    pub fn value(self, u: f64) -> f64 {
        if self.support().is_some_and(|s| u.abs() >= s) {
            0.0
        } else {
            self.norm() * self.profile(u)
        }
    }

    /// Half-width of the support at unit bandwidth (1 for the compact kernels), `None` for
    /// the Gaussian.
    pub fn support(self) -> Option<f64> {
        match self {
            Self::Gaussian => None,
            Self::Cosine | Self::Epanechnikov | Self::Tophat => Some(1.0),
        }
    }

    /// Standard deviation of the kernel at unit bandwidth: 1 (Gaussian),
    /// `sqrt(1 - 8 / pi^2)` (cosine), `sqrt(1 / 5)` (Epanechnikov), `sqrt(1 / 3)` (tophat).
    pub fn std_dev(self) -> f64 {
        match self {
            Self::Gaussian => 1.0,
            Self::Cosine => (1.0 - 8.0 / (PI * PI)).sqrt(),
            Self::Epanechnikov => 0.2_f64.sqrt(),
            Self::Tophat => (1.0_f64 / 3.0).sqrt(),
        }
    }

    /// Unnormalised shape inside the support.
    fn profile(self, u: f64) -> f64 {
        match self {
            Self::Gaussian => (-0.5 * u * u).exp(),
            Self::Cosine => (FRAC_PI_2 * u).cos(),
            Self::Epanechnikov => 1.0 - u * u,
            Self::Tophat => 1.0,
        }
    }

    /// The constant that makes `norm * profile` integrate to 1.
    fn norm(self) -> f64 {
        match self {
            Self::Gaussian => 1.0 / (2.0 * PI).sqrt(),
            Self::Cosine => FRAC_PI_4,
            Self::Epanechnikov => 0.75,
            Self::Tophat => 0.5,
        }
    }

    /// Half-width, in bandwidths, of the window of samples that contribute.
    fn reach(self) -> f64 {
        self.support().unwrap_or(GAUSSIAN_CUTOFF)
    }

    fn compact(self) -> Option<Compact> {
        match self {
            Self::Gaussian => None,
            Self::Cosine => Some(Compact::Cosine),
            Self::Epanechnikov => Some(Compact::Epanechnikov),
            Self::Tophat => Some(Compact::Tophat),
        }
    }
}

/// The kernels with bounded support, whose windowed sums follow from a few moments.
#[derive(Clone, Copy, Debug)]
enum Compact {
    Cosine,
    Epanechnikov,
    Tophat,
}

impl From<Compact> for Kernel {
    fn from(c: Compact) -> Self {
        match c {
            Compact::Cosine => Self::Cosine,
            Compact::Epanechnikov => Self::Epanechnikov,
            Compact::Tophat => Self::Tophat,
        }
    }
}

/// How the bandwidth `h` is chosen.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Bandwidth {
    /// This `h` (finite, > 0).
    Fixed(f64),
    /// Scott's rule: `h = n_eff^(-1/5) * sigma / sigma_K`.
    #[default]
    Scott,
    /// Silverman's rule: `h = (3 n_eff / 4)^(-1/5) * sigma / sigma_K`.
    Silverman,
}

/// Settings of a [`Kde`]: the kernel and how to pick its bandwidth.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct KdeConfig {
    /// The kernel (default cosine).
    pub kernel: Kernel,
    /// The bandwidth or rule (default Scott).
    pub bandwidth: Bandwidth,
}

/// `n` points from `low` to `high` inclusive, spaced like `numpy.linspace(low, high, n)`:
/// point `i` is `i * step + low` with `step = (high - low) / (n - 1)`, the last is `high`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    low: f64,
    high: f64,
    n: usize,
}

impl Grid {
    /// A grid of `n >= 2` points from `low` to `high > low`, both finite.
    pub fn new(low: f64, high: f64, n: usize) -> Result<Self, ClusterError> {
        let invalid = |reason| ClusterError::InvalidGrid {
            low,
            high,
            n,
            reason,
        };
        if !low.is_finite() || !high.is_finite() {
            return Err(invalid("endpoints must be finite"));
        }
        if low >= high {
            return Err(invalid("low must be below high"));
        }
        if n < 2 {
            return Err(invalid("a grid needs at least 2 points"));
        }
        let grid = Self { low, high, n };
        if !grid.step().is_finite() {
            return Err(invalid("the span overflows f64"));
        }
        // Points never decrease; the last-but-one reaching `high` means the spacing is at
        // or below f64 resolution there, so neighbouring points would coincide.
        if grid.point(n - 2) >= high {
            return Err(invalid("points finer than f64 resolution"));
        }
        Ok(grid)
    }

    /// First point.
    pub fn low(&self) -> f64 {
        self.low
    }

    /// Last point.
    pub fn high(&self) -> f64 {
        self.high
    }

    /// Number of points.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Spacing between consecutive points.
    pub fn step(&self) -> f64 {
        (self.high - self.low) / (self.n - 1) as f64
    }

    /// Point `i` (`i < n`); points never decrease with `i`.
    pub fn point(&self, i: usize) -> f64 {
        if i + 1 == self.n {
            self.high
        } else {
            i as f64 * self.step() + self.low
        }
    }

    /// All points, ascending.
    pub fn points(&self) -> impl ExactSizeIterator<Item = f64> + '_ {
        (0..self.n).map(|i| self.point(i))
    }
}

/// A fitted one-dimensional kernel density: sorted samples, normalised weights, a kernel
/// and a resolved bandwidth.
///
/// ```
/// use concord_cluster::{Bandwidth, Grid, Kde, KdeConfig, Kernel};
///
/// let config = KdeConfig { kernel: Kernel::Cosine, bandwidth: Bandwidth::Fixed(0.5) };
/// let kde = Kde::new(&[-1.0, 1.0], config)?;
/// // Each sample carries half the mass; the cosine kernel peaks at pi / (4 h).
/// assert!((kde.density(1.0) - 0.5 * std::f64::consts::PI / 2.0).abs() < 1e-12);
/// assert_eq!(kde.density(0.0), 0.0);
/// let grid = Grid::new(-2.0, 2.0, 401)?;
/// let values = kde.evaluate(&grid);
/// let mass: f64 = values.iter().sum::<f64>() * grid.step();
/// assert!((mass - 1.0).abs() < 1e-4);
/// # Ok::<(), concord_cluster::ClusterError>(())
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Kde {
    kernel: Kernel,
    bandwidth: f64,
    samples: Vec<f64>,
    weights: Vec<f64>,
}

impl Kde {
    /// Fits equally weighted `samples`.
    pub fn new(samples: &[f64], config: KdeConfig) -> Result<Self, ClusterError> {
        Self::fit(samples, vec![1.0; samples.len()], config)
    }

    /// Fits `samples` with non-negative `weights` (normalised internally; at least one
    /// must be positive).
    pub fn weighted(
        samples: &[f64],
        weights: &[f64],
        config: KdeConfig,
    ) -> Result<Self, ClusterError> {
        if weights.len() != samples.len() {
            return Err(ClusterError::WeightCount {
                samples: samples.len(),
                weights: weights.len(),
            });
        }
        if let Some(index) = weights.iter().position(|w| !(w.is_finite() && *w >= 0.0)) {
            return Err(ClusterError::InvalidWeight {
                index,
                value: weights[index],
            });
        }
        Self::fit(samples, weights.to_vec(), config)
    }

    fn fit(samples: &[f64], weights: Vec<f64>, config: KdeConfig) -> Result<Self, ClusterError> {
        if samples.is_empty() {
            return Err(ClusterError::NoSamples);
        }
        if let Some(index) = samples.iter().position(|x| !x.is_finite()) {
            return Err(ClusterError::NonFiniteSample {
                index,
                value: samples[index],
            });
        }
        let total = weights.iter().fold(0.0, |sum, w| sum + w);
        if total <= 0.0 {
            return Err(ClusterError::ZeroTotalWeight);
        }
        let mut order: Vec<usize> = (0..samples.len()).collect();
        order.sort_by(|&a, &b| samples[a].total_cmp(&samples[b]));
        let samples: Vec<f64> = order.iter().map(|&i| samples[i]).collect();
        let weights: Vec<f64> = order.iter().map(|&i| weights[i] / total).collect();
        let bandwidth = resolve_bandwidth(config, &samples, &weights)?;
        Ok(Self {
            kernel: config.kernel,
            bandwidth,
            samples,
            weights,
        })
    }

    /// The kernel.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// The bandwidth `h` in use (the rule's result for Scott and Silverman).
    pub fn bandwidth(&self) -> f64 {
        self.bandwidth
    }

    /// The density at `x` (NaN for NaN `x`).
    pub fn density(&self, x: f64) -> f64 {
        if x.is_nan() {
            return f64::NAN;
        }
        let half = self.kernel.reach() * self.bandwidth;
        let lo = self.samples.partition_point(|&xi| x - xi >= half);
        let hi = self.samples.partition_point(|&xi| x - xi > -half);
        self.direct_sum(x, lo..hi)
    }

    /// The density at every point of `grid`.
    ///
    /// Compact kernels cost `O(n_samples + n_grid)`: a window of the samples within reach
    /// slides along the grid while running kernel moments about a nearby anchor are updated
    /// as samples enter and leave (the anchor moves, and the moments are recomputed, once
    /// the grid has moved a bandwidth away from it, which keeps every term of order 1). The
    /// Gaussian sums each window directly, `O(n_samples + n_grid * window)`.
    pub fn evaluate(&self, grid: &Grid) -> Vec<f64> {
        match self.kernel.compact() {
            Some(kernel) => self.moment_sweep(kernel, grid),
            None => {
                let mut window = Window::default();
                let half = GAUSSIAN_CUTOFF * self.bandwidth;
                grid.points()
                    .map(|x| {
                        window.slide(&self.samples, x, half);
                        self.direct_sum(x, window.lo..window.hi)
                    })
                    .collect()
            }
        }
    }

    /// `sum_i w_i K((x - x_i) / h) / h` over the samples in `range`.
    fn direct_sum(&self, x: f64, range: Range<usize>) -> f64 {
        let h = self.bandwidth;
        let sum = range.fold(0.0, |sum, i| {
            sum + self.weights[i] * self.kernel.profile((x - self.samples[i]) / h)
        });
        sum * self.kernel.norm() / h
    }

    fn moment_sweep(&self, kernel: Compact, grid: &Grid) -> Vec<f64> {
        let h = self.bandwidth;
        let mut window = Window::default();
        let mut moments = Moments::new(kernel, grid.low(), h);
        grid.points()
            .map(|x| {
                let (entered, left) = window.slide(&self.samples, x, h);
                if (x - moments.anchor).abs() > h {
                    moments = Moments::new(kernel, x, h);
                    for i in window.lo..window.hi {
                        moments.add(self.samples[i], self.weights[i], 1.0);
                    }
                } else {
                    for i in entered {
                        moments.add(self.samples[i], self.weights[i], 1.0);
                    }
                    for i in left {
                        moments.add(self.samples[i], self.weights[i], -1.0);
                    }
                }
                if window.lo == window.hi {
                    0.0
                } else {
                    moments.density(x)
                }
            })
            .collect()
    }
}

/// Applies the bandwidth rule; see [`Bandwidth`] and docs/cluster.md for the formulas.
fn resolve_bandwidth(
    config: KdeConfig,
    samples: &[f64],
    weights: &[f64],
) -> Result<f64, ClusterError> {
    let (factor, rule) = match config.bandwidth {
        Bandwidth::Fixed(h) => {
            return if h.is_finite() && h > 0.0 {
                Ok(h)
            } else {
                Err(ClusterError::InvalidBandwidth(h))
            };
        }
        Bandwidth::Scott => (1.0, "Scott"),
        Bandwidth::Silverman => (0.75, "Silverman"),
    };
    let sum_w2 = weights.iter().fold(0.0, |s, w| s + w * w);
    let effective_n = 1.0 / sum_w2;
    let mean = samples.iter().zip(weights).fold(0.0, |s, (x, w)| s + w * x);
    let spread = samples
        .iter()
        .zip(weights)
        .fold(0.0, |s, (x, w)| s + w * (x - mean) * (x - mean));
    // scipy's weighted covariance with `bias=False`: divide by `1 - sum w^2`.
    let std_dev = (spread / (1.0 - sum_w2)).sqrt();
    let h = (factor * effective_n).powf(-0.2) * std_dev / config.kernel.std_dev();
    if h.is_finite() && h > 0.0 {
        Ok(h)
    } else {
        Err(ClusterError::DegenerateSamples {
            rule,
            effective_n,
            std_dev,
        })
    }
}

/// The sorted samples `lo..hi` within reach of the current point.
#[derive(Default)]
struct Window {
    lo: usize,
    hi: usize,
}

impl Window {
    /// Moves to the samples with `|x - x_i| < half` (the same test as scikit-learn's
    /// `dist < h`), for `x` not below the previous call's, and returns the samples that
    /// entered and the ones that left.
    fn slide(&mut self, xs: &[f64], x: f64, half: f64) -> (Range<usize>, Range<usize>) {
        let (old_lo, old_hi) = (self.lo, self.hi);
        while self.hi < xs.len() && x - xs[self.hi] > -half {
            self.hi += 1;
        }
        while self.lo < self.hi && x - xs[self.lo] >= half {
            self.lo += 1;
        }
        (old_hi.max(self.lo)..self.hi, old_lo..self.lo.min(old_hi))
    }
}

/// Running weighted moments of the window's samples about `anchor`, in units of `h`, from
/// which a compact kernel's density follows in O(1):
/// - tophat: `m0 = sum w`;
/// - Epanechnikov: `m = sum w (1, v, v^2)` with `v = (x_i - anchor) / h`, and
///   `sum w (1 - (t - v)^2) = m0 (1 - t^2) + 2 t m1 - m2` at `t = (x - anchor) / h`;
/// - cosine: `m = sum w (cos(pi v / 2), sin(pi v / 2))`, and
///   `sum w cos(pi (t - v) / 2) = cos(pi t / 2) m0 + sin(pi t / 2) m1`.
struct Moments {
    kernel: Compact,
    anchor: f64,
    h: f64,
    m: [f64; 3],
}

impl Moments {
    fn new(kernel: Compact, anchor: f64, h: f64) -> Self {
        Self {
            kernel,
            anchor,
            h,
            m: [0.0; 3],
        }
    }

    /// Adds (`sign = 1`) or removes (`sign = -1`) a sample.
    fn add(&mut self, xi: f64, w: f64, sign: f64) {
        let w = sign * w;
        let v = (xi - self.anchor) / self.h;
        match self.kernel {
            Compact::Tophat => self.m[0] += w,
            Compact::Epanechnikov => {
                self.m[0] += w;
                self.m[1] += w * v;
                self.m[2] += w * v * v;
            }
            Compact::Cosine => {
                let (s, c) = (FRAC_PI_2 * v).sin_cos();
                self.m[0] += w * c;
                self.m[1] += w * s;
            }
        }
    }

    /// The density at `x`; rounding in the running sums can leave a value a few ulps
    /// below 0 where the window's mass is nearly 0, which is clamped.
    fn density(&self, x: f64) -> f64 {
        let t = (x - self.anchor) / self.h;
        let [m0, m1, m2] = self.m;
        let sum = match self.kernel {
            Compact::Tophat => m0,
            Compact::Epanechnikov => m0 * (1.0 - t * t) + 2.0 * t * m1 - m2,
            Compact::Cosine => {
                let (s, c) = (FRAC_PI_2 * t).sin_cos();
                c * m0 + s * m1
            }
        };
        (sum * Kernel::from(self.kernel).norm() / self.h).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(kernel: Kernel, bandwidth: Bandwidth) -> KdeConfig {
        KdeConfig { kernel, bandwidth }
    }

    #[test]
    fn grid_matches_linspace() {
        let g = Grid::new(-1.0, 1.0, 201).unwrap();
        assert_eq!(g.point(0), -1.0);
        assert_eq!(g.point(200), 1.0);
        assert_eq!(g.point(150), 150.0 * 0.01 - 1.0);
        assert_eq!(g.points().len(), 201);
        assert!(g.points().zip(g.points().skip(1)).all(|(a, b)| a <= b));
    }

    #[test]
    fn invalid_grids_are_rejected() {
        for (low, high, n) in [
            (0.0, 1.0, 1),
            (1.0, 1.0, 5),
            (2.0, 1.0, 5),
            (f64::NAN, 1.0, 5),
            (0.0, f64::INFINITY, 5),
            (-f64::MAX, f64::MAX, 5),
            (1.0, 1.0 + 4.0 * f64::EPSILON, 100),
        ] {
            assert!(
                matches!(
                    Grid::new(low, high, n),
                    Err(ClusterError::InvalidGrid { .. })
                ),
                "{low} {high} {n}"
            );
        }
    }

    #[test]
    fn kernels_integrate_to_one_with_their_stated_variance() {
        for kernel in [
            Kernel::Gaussian,
            Kernel::Cosine,
            Kernel::Epanechnikov,
            Kernel::Tophat,
        ] {
            // Midpoint rule on cells aligned with the support edges.
            let n = 200_000;
            let (a, b) = (-10.0, 10.0);
            let dx = (b - a) / n as f64;
            let mid = |i: usize| a + (i as f64 + 0.5) * dx;
            let mass: f64 = (0..n).map(|i| kernel.value(mid(i))).sum::<f64>() * dx;
            let var: f64 = (0..n)
                .map(|i| mid(i).powi(2) * kernel.value(mid(i)))
                .sum::<f64>()
                * dx;
            assert!((mass - 1.0).abs() < 1e-8, "{kernel:?} mass {mass}");
            assert!(
                (var.sqrt() - kernel.std_dev()).abs() < 1e-6,
                "{kernel:?} std {var}"
            );
        }
    }

    #[test]
    fn scott_and_silverman_follow_scipy_for_the_gaussian() {
        // samples 0..=3: mean 1.5, unbiased variance 5/3, n = 4.
        let samples = [3.0, 0.0, 2.0, 1.0];
        let sigma = (5.0_f64 / 3.0).sqrt();
        let scott = Kde::new(&samples, config(Kernel::Gaussian, Bandwidth::Scott)).unwrap();
        assert!((scott.bandwidth() - 4.0_f64.powf(-0.2) * sigma).abs() < 1e-15);
        let silverman = Kde::new(&samples, config(Kernel::Gaussian, Bandwidth::Silverman)).unwrap();
        assert!((silverman.bandwidth() - 3.0_f64.powf(-0.2) * sigma).abs() < 1e-15);
        let cosine = Kde::new(&samples, config(Kernel::Cosine, Bandwidth::Scott)).unwrap();
        assert!((cosine.bandwidth() * Kernel::Cosine.std_dev() - scott.bandwidth()).abs() < 1e-15);
    }

    #[test]
    fn weights_enter_the_bandwidth_rule_as_in_scipy() {
        // Integer weights equal repeated samples in the mean and effective size; scipy's
        // variance then divides by 1 - sum w^2 (normalised weights).
        let k = Kde::weighted(&[0.0, 1.0], &[1.0, 3.0], KdeConfig::default()).unwrap();
        let (w0, w1) = (0.25_f64, 0.75_f64);
        let var = (w0 * 0.75 * 0.75 + w1 * 0.25 * 0.25) / (1.0 - w0 * w0 - w1 * w1);
        let n_eff = 1.0 / (w0 * w0 + w1 * w1);
        let expected = n_eff.powf(-0.2) * var.sqrt() / Kernel::Cosine.std_dev();
        assert!((k.bandwidth() - expected).abs() < 1e-15);
    }

    #[test]
    fn degenerate_and_invalid_inputs_are_errors() {
        let scott = KdeConfig::default();
        assert_eq!(Kde::new(&[], scott), Err(ClusterError::NoSamples));
        assert!(matches!(
            Kde::new(&[2.0, 2.0], scott),
            Err(ClusterError::DegenerateSamples { rule: "Scott", .. })
        ));
        assert!(matches!(
            Kde::weighted(&[1.0, 2.0], &[1.0, 0.0], scott),
            Err(ClusterError::DegenerateSamples { .. })
        ));
        assert!(matches!(
            Kde::new(&[1.0, f64::NAN], scott),
            Err(ClusterError::NonFiniteSample { index: 1, .. })
        ));
        assert_eq!(
            Kde::weighted(&[1.0], &[1.0, 2.0], scott),
            Err(ClusterError::WeightCount {
                samples: 1,
                weights: 2
            })
        );
        assert!(matches!(
            Kde::weighted(&[1.0, 2.0], &[1.0, -1.0], scott),
            Err(ClusterError::InvalidWeight { index: 1, .. })
        ));
        assert_eq!(
            Kde::weighted(&[1.0, 2.0], &[0.0, 0.0], scott),
            Err(ClusterError::ZeroTotalWeight)
        );
        for h in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                Kde::new(&[1.0], config(Kernel::Tophat, Bandwidth::Fixed(h))),
                Err(ClusterError::InvalidBandwidth(_))
            ));
        }
    }

    #[test]
    fn compact_support_is_strict_like_scikit_learn() {
        let kde = Kde::new(&[0.0], config(Kernel::Tophat, Bandwidth::Fixed(0.5))).unwrap();
        assert_eq!(kde.density(0.5), 0.0);
        assert_eq!(kde.density(-0.5), 0.0);
        assert_eq!(kde.density(0.25), 1.0);
        let grid = Grid::new(-1.0, 1.0, 5).unwrap();
        assert_eq!(kde.evaluate(&grid), vec![0.0, 0.0, 1.0, 0.0, 0.0]);
        assert!(kde.density(f64::NAN).is_nan());
    }

    #[test]
    fn sweep_equals_pointwise_far_from_the_origin() {
        // Narrow bandwidth on a distant, wide range: the anchored moments keep precision.
        let samples: Vec<f64> = (0..500_i32)
            .map(|i| 1.0e4 + (f64::from(i) * 0.37).sin() * 50.0)
            .collect();
        for kernel in [
            Kernel::Cosine,
            Kernel::Epanechnikov,
            Kernel::Tophat,
            Kernel::Gaussian,
        ] {
            let kde = Kde::new(&samples, config(kernel, Bandwidth::Fixed(0.8))).unwrap();
            let grid = Grid::new(1.0e4 - 60.0, 1.0e4 + 60.0, 3001).unwrap();
            for (x, v) in grid.points().zip(kde.evaluate(&grid)) {
                let direct = kde.density(x);
                assert!(
                    (v - direct).abs() <= 1e-12 * direct.max(1.0),
                    "{kernel:?} {x}"
                );
            }
        }
    }
}
