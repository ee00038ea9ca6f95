//! Peak detection on a sampled curve, with scipy.signal's definitions of peaks and
//! prominence.

use crate::ClusterError;

/// Filters for [`find_peaks`]; `None` keeps every peak.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PeakOptions {
    /// Keep peaks with `height >= min_height`.
    pub min_height: Option<f64>,
    /// Keep peaks with `prominence >= min_prominence`.
    pub min_prominence: Option<f64>,
}

/// A peak of a sampled curve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Peak {
    /// Index of the peak (the middle of a plateau, rounded down).
    pub index: usize,
    /// The curve's value there.
    pub height: f64,
    /// How far the peak rises above the higher of its two bases, as
    /// `scipy.signal.peak_prominences` (no window) defines it.
    pub prominence: f64,
}

/// The peaks of `y`, highest first (ties by index).
///
/// A peak is a strict local maximum: a value, or a plateau of equal values, with a lower
/// neighbour on both sides, so the two endpoints never are; a plateau reports its middle
/// index rounded down (as `scipy.signal.find_peaks`). A peak's prominence is its height
/// minus the higher of the two minima of `y` between it and the nearest strictly higher
/// value on each side (or the end of the curve). `O(n)`.
///
/// Errors when a value of `y` or a threshold is NaN (or `y` holds an infinity).
///
/// ```
/// use concord_cluster::{PeakOptions, find_peaks};
///
/// let y = [0.0, 2.0, 1.0, 3.0, 3.0, 0.0, 1.0, 0.5];
/// let peaks = find_peaks(&y, PeakOptions::default())?;
/// let found: Vec<(usize, f64)> = peaks.iter().map(|p| (p.index, p.prominence)).collect();
/// assert_eq!(found, vec![(3, 3.0), (1, 1.0), (6, 0.5)]);
/// let tall = PeakOptions { min_prominence: Some(1.0), ..PeakOptions::default() };
/// assert_eq!(find_peaks(&y, tall)?.len(), 2);
/// # Ok::<(), concord_cluster::ClusterError>(())
/// ```
pub fn find_peaks(y: &[f64], options: PeakOptions) -> Result<Vec<Peak>, ClusterError> {
    if let Some(index) = y.iter().position(|v| !v.is_finite()) {
        return Err(ClusterError::NonFiniteCurve {
            index,
            value: y[index],
        });
    }
    for (name, threshold) in [
        ("min_height", options.min_height),
        ("min_prominence", options.min_prominence),
    ] {
        if let Some(value) = threshold.filter(|t| t.is_nan()) {
            return Err(ClusterError::InvalidThreshold { name, value });
        }
    }
    let left = base_minima(y.iter().copied());
    let mut right = base_minima(y.iter().rev().copied());
    right.reverse();
    let mut peaks: Vec<Peak> = local_maxima(y)
        .into_iter()
        .map(|index| Peak {
            index,
            height: y[index],
            prominence: y[index] - left[index].max(right[index]),
        })
        .filter(|p| options.min_height.is_none_or(|h| p.height >= h))
        .filter(|p| options.min_prominence.is_none_or(|m| p.prominence >= m))
        .collect();
    peaks.sort_by(|a, b| b.height.total_cmp(&a.height).then(a.index.cmp(&b.index)));
    Ok(peaks)
}

/// Indices of strict local maxima, plateaus reduced to their middle (rounded down), in
/// ascending order.
fn local_maxima(y: &[f64]) -> Vec<usize> {
    let mut peaks = Vec::new();
    let last = y.len().saturating_sub(1);
    let mut i = 1;
    while i < last {
        if y[i - 1] < y[i] {
            let mut ahead = i + 1;
            while ahead < last && y[ahead] == y[i] {
                ahead += 1;
            }
            if y[ahead] < y[i] {
                peaks.push((i + ahead - 1) / 2);
                i = ahead;
            }
        }
        i += 1;
    }
    peaks
}

/// For each position `i` of `values`, the minimum over `(j, i]` where `j` is the last
/// earlier position holding a strictly greater value (or the start). A monotonic stack
/// of `(value, minimum since the previous stack entry)` gives all of them in `O(n)`.
fn base_minima(values: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut stack: Vec<(f64, f64)> = Vec::new();
    values
        .map(|v| {
            let mut low = v;
            while let Some(&(top, segment_min)) = stack.last() {
                if top > v {
                    break;
                }
                low = low.min(segment_min);
                stack.pop();
            }
            stack.push((v, low));
            low
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn indices(y: &[f64]) -> Vec<usize> {
        let mut found: Vec<usize> = find_peaks(y, PeakOptions::default())
            .unwrap()
            .iter()
            .map(|p| p.index)
            .collect();
        found.sort_unstable();
        found
    }

    #[test]
    fn endpoints_and_open_plateaus_are_not_peaks() {
        assert!(indices(&[3.0, 1.0, 2.0]).is_empty());
        assert!(indices(&[0.0, 1.0, 1.0]).is_empty());
        assert!(indices(&[1.0, 1.0, 1.0, 1.0]).is_empty());
        assert!(indices(&[]).is_empty());
        assert!(indices(&[1.0]).is_empty());
        assert_eq!(indices(&[0.0, 1.0, 1.0, 0.0]), vec![1]);
        assert_eq!(indices(&[0.0, 1.0, 1.0, 1.0, 0.0]), vec![2]);
        // A shoulder (rise, flat, rise) is not a peak.
        assert_eq!(indices(&[0.0, 1.0, 1.0, 2.0, 0.0]), vec![3]);
    }

    #[test]
    fn equal_heights_are_ordered_by_index() {
        let y = [0.0, 1.0, 0.0, 2.0, 0.0, 1.0, 0.0];
        let peaks = find_peaks(&y, PeakOptions::default()).unwrap();
        let order: Vec<usize> = peaks.iter().map(|p| p.index).collect();
        assert_eq!(order, vec![3, 1, 5]);
    }

    #[test]
    fn height_filter_is_inclusive() {
        let y = [0.0, 1.0, 0.0, 2.0, 0.0];
        let only = PeakOptions {
            min_height: Some(2.0),
            ..PeakOptions::default()
        };
        let peaks = find_peaks(&y, only).unwrap();
        assert_eq!(peaks.len(), 1);
        assert_eq!(peaks[0].index, 3);
    }

    #[test]
    fn invalid_inputs_are_errors() {
        assert!(matches!(
            find_peaks(&[0.0, f64::NAN], PeakOptions::default()),
            Err(ClusterError::NonFiniteCurve { index: 1, .. })
        ));
        let nan = PeakOptions {
            min_prominence: Some(f64::NAN),
            ..PeakOptions::default()
        };
        assert!(matches!(
            find_peaks(&[0.0], nan),
            Err(ClusterError::InvalidThreshold {
                name: "min_prominence",
                ..
            })
        ));
    }
}
