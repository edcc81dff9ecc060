//! The minimum enclosing circle of a point set (Welzl's algorithm, iterative form).
//!
//! Points are visited in a fixed pseudo-random order (expected linear time); a point outside
//! the current circle must lie on the boundary of the circle of the points seen so far, which
//! gives the three nested loops (one, two and three boundary points). The result is
//! deterministic for a given input order.

use purkinje_core::Pixel;

/// A circle in pixel coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// Centre, px.
    pub centre: Pixel,
    /// Radius, px.
    pub radius: f64,
}

impl Circle {
    /// True when `p` lies inside or on the circle (a relative tolerance of 1e-9 covers
    /// rounding on the boundary).
    pub fn contains(&self, p: Pixel) -> bool {
        self.centre.distance(&p) <= self.radius * (1.0 + 1e-9) + 1e-9
    }

    fn from_two(a: Pixel, b: Pixel) -> Circle {
        Circle {
            centre: Pixel::new((a.x + b.x) / 2.0, (a.y + b.y) / 2.0),
            radius: a.distance(&b) / 2.0,
        }
    }

    /// The circle through three points; for (nearly) collinear points the circle on the
    /// farthest pair.
    fn from_three(a: Pixel, b: Pixel, c: Pixel) -> Circle {
        let (bx, by) = (b.x - a.x, b.y - a.y);
        let (cx, cy) = (c.x - a.x, c.y - a.y);
        let d = 2.0 * (bx * cy - by * cx);
        let scale = (bx * bx + by * by).max(cx * cx + cy * cy);
        if d.abs() <= 1e-12 * scale {
            let pairs = [(a, b), (a, c), (b, c)];
            let (p, q) = pairs
                .into_iter()
                .max_by(|x, y| x.0.distance(&x.1).total_cmp(&y.0.distance(&y.1)))
                .unwrap_or((a, b));
            return Circle::from_two(p, q);
        }
        let b2 = bx * bx + by * by;
        let c2 = cx * cx + cy * cy;
        let ux = (cy * b2 - by * c2) / d;
        let uy = (bx * c2 - cx * b2) / d;
        let centre = Pixel::new(a.x + ux, a.y + uy);
        Circle { centre, radius: (ux * ux + uy * uy).sqrt() }
    }
}

/// The smallest circle containing every point, or `None` for no points.
pub fn min_enclosing_circle(points: &[Pixel]) -> Option<Circle> {
    let first = *points.first()?;
    // A fixed shuffle (Fisher–Yates driven by a 64-bit LCG): expected O(n), reproducible.
    let mut p: Vec<Pixel> = points.to_vec();
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15 ^ points.len() as u64;
    for i in (1..p.len()).rev() {
        s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        let j = ((s >> 33) % (i as u64 + 1)) as usize;
        p.swap(i, j);
    }
    let mut c = Circle { centre: first, radius: 0.0 };
    for i in 0..p.len() {
        if c.contains(p[i]) {
            continue;
        }
        c = Circle { centre: p[i], radius: 0.0 };
        for j in 0..i {
            if c.contains(p[j]) {
                continue;
            }
            c = Circle::from_two(p[i], p[j]);
            for k in 0..j {
                if !c.contains(p[k]) {
                    c = Circle::from_three(p[i], p[j], p[k]);
                }
            }
        }
    }
    Some(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_cases() {
        assert!(min_enclosing_circle(&[]).is_none());
        let c = min_enclosing_circle(&[Pixel::new(3.0, 4.0)]).unwrap();
        assert_eq!((c.centre, c.radius), (Pixel::new(3.0, 4.0), 0.0));
        let c = min_enclosing_circle(&[Pixel::new(0.0, 0.0), Pixel::new(4.0, 0.0)]).unwrap();
        assert!((c.radius - 2.0).abs() < 1e-12 && c.centre.distance(&Pixel::new(2.0, 0.0)) < 1e-12);
        // collinear points: the circle on the two ends
        let line: Vec<Pixel> = (0..10).map(|i| Pixel::new(i as f64, 2.0 * i as f64)).collect();
        let c = min_enclosing_circle(&line).unwrap();
        assert!((c.radius - line[0].distance(&line[9]) / 2.0).abs() < 1e-9);
        // an equilateral triangle: the circumcircle
        let h = 3f64.sqrt() / 2.0;
        let tri = [Pixel::new(0.0, 0.0), Pixel::new(1.0, 0.0), Pixel::new(0.5, h)];
        let c = min_enclosing_circle(&tri).unwrap();
        assert!((c.radius - 1.0 / 3f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn points_on_a_circle_give_that_circle() {
        let pts: Vec<Pixel> = (0..50)
            .map(|i| {
                let a = i as f64 * 0.7;
                Pixel::new(100.0 + 20.0 * a.cos(), 50.0 + 20.0 * a.sin())
            })
            .collect();
        let c = min_enclosing_circle(&pts).unwrap();
        assert!(c.centre.distance(&Pixel::new(100.0, 50.0)) < 1e-6);
        assert!((c.radius - 20.0).abs() < 1e-6);
    }
}
