//! Axis-aligned boxes: obstacles and workspaces.

/// A closed axis-aligned box in `N` dimensions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Aabb<const N: usize> {
    low: [f64; N],
    high: [f64; N],
}

impl<const N: usize> Aabb<N> {
    pub(crate) fn new(low: [f64; N], high: [f64; N]) -> Self {
        Self { low, high }
    }

    pub(crate) fn around(centre: [f64; N], half_extent: [f64; N]) -> Self {
        Self {
            low: std::array::from_fn(|i| centre[i] - half_extent[i]),
            high: std::array::from_fn(|i| centre[i] + half_extent[i]),
        }
    }

    pub(crate) fn low(&self) -> [f64; N] {
        self.low
    }

    pub(crate) fn high(&self) -> [f64; N] {
        self.high
    }

    pub(crate) fn contains(&self, p: &[f64; N]) -> bool {
        (0..N).all(|i| p[i] >= self.low[i] && p[i] <= self.high[i])
    }

    /// Whether `inner` lies wholly inside this box (boundaries may touch).
    pub(crate) fn contains_box(&self, inner: &Self) -> bool {
        self.contains(&inner.low) && self.contains(&inner.high)
    }

    /// Whether the straight move from `a` to `b` touches the box anywhere, not only at its
    /// end: a fast move must not cut through a corner (slab method).
    pub(crate) fn touches_segment(&self, a: &[f64; N], b: &[f64; N]) -> bool {
        let (mut enter, mut exit) = (0.0_f64, 1.0_f64);
        for i in 0..N {
            let d = b[i] - a[i];
            if d == 0.0 {
                if a[i] < self.low[i] || a[i] > self.high[i] {
                    return false;
                }
            } else {
                let t_low = (self.low[i] - a[i]) / d;
                let t_high = (self.high[i] - a[i]) / d;
                enter = enter.max(t_low.min(t_high));
                exit = exit.min(t_low.max(t_high));
                if enter > exit {
                    return false;
                }
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_square() -> Aabb<2> {
        Aabb::around([0.5, 0.5], [0.1, 0.1])
    }

    #[test]
    fn contains_its_closed_boundary() {
        let b = unit_square();
        assert!(b.contains(&[0.4, 0.6]));
        assert!(!b.contains(&[0.39, 0.5]));
    }

    #[test]
    fn contains_box_needs_both_corners_inside() {
        let b = unit_square();
        assert!(b.contains_box(&Aabb::around([0.5, 0.5], [0.1, 0.05])));
        assert!(!b.contains_box(&Aabb::around([0.55, 0.5], [0.1, 0.05])));
    }

    #[test]
    fn segments_that_cut_a_corner_touch() {
        let b = unit_square();
        // Both ends outside, the middle inside the corner.
        assert!(b.touches_segment(&[0.36, 0.55], &[0.44, 0.63]));
        assert!(!b.touches_segment(&[0.3, 0.58], &[0.38, 0.68]));
        // Ending exactly on the face is touching.
        assert!(b.touches_segment(&[0.5, 0.3], &[0.5, 0.4]));
        assert!(!b.touches_segment(&[0.5, 0.3], &[0.5, 0.39]));
        // Parallel to a face, outside it.
        assert!(!b.touches_segment(&[0.7, 0.3], &[0.7, 0.9]));
    }
}
