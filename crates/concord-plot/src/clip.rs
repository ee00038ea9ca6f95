//! Clipping to a panel's axis ranges: plotters maps coordinates linearly and draws whatever
//! it is given, so a fixed axis range would otherwise let data spill over the labels.

/// The visible data rectangle `[x.0, x.1] x [y.0, y.1]`.
pub(crate) struct Bounds {
    pub(crate) x: (f64, f64),
    pub(crate) y: (f64, f64),
}

type Point = (f64, f64);

/// One border of [`Bounds`] for polygon clipping: which side of the line at the value is
/// inside, where a segment crosses that line, and the value.
type Edge = (fn(Point, f64) -> bool, fn(Point, Point, f64) -> Point, f64);

impl Bounds {
    pub(crate) fn contains(&self, (x, y): Point) -> bool {
        self.x.0 <= x && x <= self.x.1 && self.y.0 <= y && y <= self.y.1
    }

    /// A computed border point, pulled back inside: rounding in `a + t * d` can leave it
    /// outside by far more than a tiny range is wide, and plotters' pixel mapping overflows
    /// on points far outside its range.
    fn clamp(&self, (x, y): Point) -> Point {
        (x.clamp(self.x.0, self.x.1), y.clamp(self.y.0, self.y.1))
    }

    /// The visible part of segment `a -> b` (Liang–Barsky), if any.
    fn segment(&self, a: Point, b: Point) -> Option<(Point, Point)> {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let mut t0: f64 = 0.0;
        let mut t1: f64 = 1.0;
        for (p, q) in [
            (-dx, a.0 - self.x.0),
            (dx, self.x.1 - a.0),
            (-dy, a.1 - self.y.0),
            (dy, self.y.1 - a.1),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
        (t0 <= t1).then_some((
            self.clamp((a.0 + t0 * dx, a.1 + t0 * dy)),
            self.clamp((a.0 + t1 * dx, a.1 + t1 * dy)),
        ))
    }

    /// The visible pieces of a polyline, in order. A lone point is kept when visible.
    pub(crate) fn polyline(&self, line: &[Point]) -> Vec<Vec<Point>> {
        if let [only] = line {
            return if self.contains(*only) {
                vec![vec![*only]]
            } else {
                Vec::new()
            };
        }
        let mut pieces: Vec<Vec<Point>> = Vec::new();
        for pair in line.windows(2) {
            let Some((start, end)) = self.segment(pair[0], pair[1]) else {
                continue;
            };
            match pieces.last_mut() {
                Some(piece) if piece.last() == Some(&start) => piece.push(end),
                _ => pieces.push(vec![start, end]),
            }
        }
        pieces
    }

    /// The visible part of a polygon (Sutherland–Hodgman; exact for convex polygons, and
    /// for the bands drawn here it only adds zero-area edges along the border).
    pub(crate) fn polygon(&self, polygon: &[Point]) -> Vec<Point> {
        let edges: [Edge; 4] = [
            (|p, v| p.0 >= v, cross_x, self.x.0),
            (|p, v| p.0 <= v, cross_x, self.x.1),
            (|p, v| p.1 >= v, cross_y, self.y.0),
            (|p, v| p.1 <= v, cross_y, self.y.1),
        ];
        let mut current = polygon.to_vec();
        for (inside, cross, v) in edges {
            let Some(&last) = current.last() else {
                break;
            };
            let mut next = Vec::with_capacity(current.len() + 4);
            let mut previous = last;
            for &point in &current {
                match (inside(previous, v), inside(point, v)) {
                    (true, true) => next.push(point),
                    (true, false) => next.push(self.clamp(cross(previous, point, v))),
                    (false, true) => {
                        next.push(self.clamp(cross(previous, point, v)));
                        next.push(point);
                    }
                    (false, false) => {}
                }
                previous = point;
            }
            current = next;
        }
        current
    }

    /// The visible part of an axis-aligned rectangle given by two opposite corners.
    pub(crate) fn rectangle(&self, [a, b]: [Point; 2]) -> Option<[Point; 2]> {
        let x0 = a.0.min(b.0).max(self.x.0);
        let x1 = a.0.max(b.0).min(self.x.1);
        let y0 = a.1.min(b.1).max(self.y.0);
        let y1 = a.1.max(b.1).min(self.y.1);
        (x0 <= x1 && y0 <= y1).then_some([(x0, y0), (x1, y1)])
    }
}

/// Where segment `a -> b` crosses the vertical line `x = v` (the caller knows it does).
fn cross_x(a: Point, b: Point, v: f64) -> Point {
    let t = (v - a.0) / (b.0 - a.0);
    (v, a.1 + t * (b.1 - a.1))
}

/// Where segment `a -> b` crosses the horizontal line `y = v`.
fn cross_y(a: Point, b: Point, v: f64) -> Point {
    let t = (v - a.1) / (b.1 - a.1);
    (a.0 + t * (b.0 - a.0), v)
}

#[cfg(test)]
mod tests {
    use super::*;

    const UNIT: Bounds = Bounds {
        x: (0.0, 1.0),
        y: (0.0, 1.0),
    };

    #[test]
    fn segments_are_cut_at_the_border() {
        assert_eq!(
            UNIT.segment((-1.0, 0.5), (2.0, 0.5)),
            Some(((0.0, 0.5), (1.0, 0.5)))
        );
        assert_eq!(UNIT.segment((2.0, 2.0), (3.0, 3.0)), None);
        assert_eq!(
            UNIT.segment((0.2, 0.2), (0.4, 0.6)),
            Some(((0.2, 0.2), (0.4, 0.6)))
        );
    }

    #[test]
    fn a_polyline_leaving_and_reentering_splits_in_two() {
        let pieces = UNIT.polyline(&[(0.5, 0.5), (0.5, 1.5), (0.7, 0.5), (0.9, 0.5)]);
        assert_eq!(pieces.len(), 2);
        assert_eq!(pieces[0], vec![(0.5, 0.5), (0.5, 1.0)]);
        assert_eq!(pieces[1].last(), Some(&(0.9, 0.5)));
    }

    #[test]
    fn polygons_and_rectangles_are_cut_to_the_bounds() {
        let clipped = UNIT.polygon(&[(-1.0, -1.0), (2.0, -1.0), (2.0, 2.0), (-1.0, 2.0)]);
        assert_eq!(clipped.len(), 4);
        assert!(clipped.iter().all(|&p| UNIT.contains(p)));
        assert!(
            UNIT.polygon(&[(2.0, 2.0), (3.0, 2.0), (3.0, 3.0)])
                .is_empty()
        );
        assert_eq!(
            UNIT.rectangle([(0.5, 2.0), (0.8, -1.0)]),
            Some([(0.5, 0.0), (0.8, 1.0)])
        );
        assert_eq!(UNIT.rectangle([(1.5, 0.0), (2.0, 1.0)]), None);
    }
}
