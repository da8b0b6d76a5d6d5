//! Plane polygons of a cross-section and the area integrals over them.
//!
//! Section coordinates are `[x, z]` in metres: x anterior, z to the right, the section
//! plane being normal to the bone's long axis (+Y). Integrals use Green's theorem on the
//! polygon edges, so they are exact for the polygon as given.

use serde::{Deserialize, Serialize};

/// A simple closed polygon (last vertex joins the first; do not repeat it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Polygon(pub Vec<[f64; 2]>);

/// Area moments of a plane region up to second order, about the section origin.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AreaMoments {
    /// Area.
    pub a: f64,
    /// First moments: ∫x dA, ∫z dA.
    pub sx: f64,
    pub sz: f64,
    /// Second moments: ∫x² dA, ∫z² dA, ∫xz dA.
    pub xx: f64,
    pub zz: f64,
    pub xz: f64,
}

impl AreaMoments {
    /// Centroid `[x, z]`.
    pub fn centroid(&self) -> [f64; 2] {
        [self.sx / self.a, self.sz / self.a]
    }

    /// Second moments about the centroid: (∫x'², ∫z'², ∫x'z').
    pub fn central(&self) -> (f64, f64, f64) {
        let [cx, cz] = self.centroid();
        (self.xx - self.a * cx * cx, self.zz - self.a * cz * cz, self.xz - self.a * cx * cz)
    }

    /// Moments of `self` minus `other` (a hole).
    pub fn minus(&self, o: &AreaMoments) -> AreaMoments {
        AreaMoments { a: self.a - o.a, sx: self.sx - o.sx, sz: self.sz - o.sz, xx: self.xx - o.xx, zz: self.zz - o.zz, xz: self.xz - o.xz }
    }
}

/// Why a polygon is not usable as a section contour.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PolygonError {
    #[error("polygon needs at least 3 vertices, has {0}")]
    TooFewVertices(usize),
    #[error("polygon vertex {0} is not finite")]
    NotFinite(usize),
    #[error("polygon has zero area")]
    ZeroArea,
    #[error("polygon is self-intersecting (edges {0} and {1})")]
    SelfIntersecting(usize, usize),
    #[error("polygon vertices {0} and {1} coincide")]
    RepeatedVertex(usize, usize),
}

impl Polygon {
    pub fn len(&self) -> usize {
        self.0.len()
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    fn edge(&self, i: usize) -> ([f64; 2], [f64; 2]) {
        let n = self.0.len();
        (self.0[i], self.0[(i + 1) % n])
    }

    /// Signed area: positive when the vertices run counter-clockwise in (x, z).
    pub fn signed_area(&self) -> f64 {
        (0..self.len())
            .map(|i| {
                let (p, q) = self.edge(i);
                p[0] * q[1] - q[0] * p[1]
            })
            .sum::<f64>()
            * 0.5
    }

    /// The same polygon with counter-clockwise orientation.
    pub fn counter_clockwise(&self) -> Polygon {
        let mut p = self.clone();
        if p.signed_area() < 0.0 {
            p.0.reverse();
        }
        p
    }

    /// Area moments of the enclosed region (independent of orientation).
    ///
    /// # Example
    /// ```
    /// use tibiafmu::polygon::Polygon;
    /// // 20 mm x 10 mm rectangle: I about the centroid = b h³/12
    /// let r = Polygon(vec![[0.0, 0.0], [0.02, 0.0], [0.02, 0.01], [0.0, 0.01]]);
    /// let (ixx, izz, _) = r.moments().central();
    /// assert!((r.moments().a - 2e-4).abs() < 1e-18);
    /// assert!((izz - 0.02 * 0.01f64.powi(3) / 12.0).abs() < 1e-20); // ∫z² dA
    /// assert!((ixx - 0.01 * 0.02f64.powi(3) / 12.0).abs() < 1e-20);
    /// ```
    pub fn moments(&self) -> AreaMoments {
        let mut m = AreaMoments::default();
        for i in 0..self.len() {
            let ([x0, z0], [x1, z1]) = self.edge(i);
            let c = x0 * z1 - x1 * z0;
            m.a += c / 2.0;
            m.sx += (x0 + x1) * c / 6.0;
            m.sz += (z0 + z1) * c / 6.0;
            m.xx += (x0 * x0 + x0 * x1 + x1 * x1) * c / 12.0;
            m.zz += (z0 * z0 + z0 * z1 + z1 * z1) * c / 12.0;
            m.xz += (x0 * z1 + 2.0 * x0 * z0 + 2.0 * x1 * z1 + x1 * z0) * c / 24.0;
        }
        if m.a < 0.0 {
            m = AreaMoments { a: -m.a, sx: -m.sx, sz: -m.sz, xx: -m.xx, zz: -m.zz, xz: -m.xz };
        }
        m
    }

    /// Checks that the polygon is a usable contour: finite, simple, non-degenerate.
    pub fn validate(&self) -> Result<(), PolygonError> {
        let n = self.len();
        if n < 3 {
            return Err(PolygonError::TooFewVertices(n));
        }
        if let Some(i) = self.0.iter().position(|p| !p[0].is_finite() || !p[1].is_finite()) {
            return Err(PolygonError::NotFinite(i));
        }
        let scale = self.0.iter().map(|p| p[0].abs().max(p[1].abs())).fold(0.0, f64::max);
        let tol = 1e-12 * scale.max(1e-300);
        for i in 0..n {
            for j in i + 1..n {
                let (a, b) = (self.0[i], self.0[j]);
                if (a[0] - b[0]).abs() <= tol && (a[1] - b[1]).abs() <= tol {
                    return Err(PolygonError::RepeatedVertex(i, j));
                }
            }
        }
        for i in 0..n {
            for j in i + 1..n {
                // adjacent edges share a vertex and may not be tested as crossing
                if j == i + 1 || (i == 0 && j == n - 1) {
                    continue;
                }
                let (p0, p1) = self.edge(i);
                let (q0, q1) = self.edge(j);
                if segments_intersect(p0, p1, q0, q1) {
                    return Err(PolygonError::SelfIntersecting(i, j));
                }
            }
        }
        if self.signed_area().abs() <= tol * scale {
            return Err(PolygonError::ZeroArea);
        }
        Ok(())
    }

    /// Whether a point lies strictly inside (even-odd rule; points on an edge count as outside
    /// or inside arbitrarily, callers use it for interior points only).
    pub fn contains(&self, p: [f64; 2]) -> bool {
        let mut inside = false;
        for i in 0..self.len() {
            let (a, b) = self.edge(i);
            if (a[1] > p[1]) != (b[1] > p[1]) {
                let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
                if x > p[0] {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// Whether `inner` lies inside `self`: all its vertices inside and no edges crossing.
    /// Touching is allowed only through shared vertices (e.g. identical contours).
    pub fn encloses(&self, inner: &Polygon) -> bool {
        if self == inner {
            return true;
        }
        let crossing = (0..self.len()).any(|i| {
            let (p0, p1) = self.edge(i);
            (0..inner.len()).any(|j| {
                let (q0, q1) = inner.edge(j);
                segments_intersect(p0, p1, q0, q1)
            })
        });
        !crossing && inner.0.iter().all(|&p| self.contains(p))
    }

    /// Index of the edge nearest to `p` (edge i joins vertex i to i+1) and its distance.
    pub fn nearest_edge(&self, p: [f64; 2]) -> (usize, f64) {
        (0..self.len())
            .map(|i| {
                let (a, b) = self.edge(i);
                let (dx, dz) = (b[0] - a[0], b[1] - a[1]);
                let len2 = dx * dx + dz * dz;
                let t = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dz) / len2).clamp(0.0, 1.0) } else { 0.0 };
                (i, ((p[0] - a[0] - t * dx).powi(2) + (p[1] - a[1] - t * dz).powi(2)).sqrt())
            })
            .min_by(|x, y| x.1.total_cmp(&y.1))
            .unwrap_or((0, f64::INFINITY))
    }

    /// Distance from `p` to the polygon's boundary.
    pub fn distance_to_boundary(&self, p: [f64; 2]) -> f64 {
        self.nearest_edge(p).1
    }

    /// How far the ray from `origin` along the unit vector `dir` runs before it leaves the
    /// polygon: the farthest crossing (the contours are star-shaped about the origins used),
    /// None when it crosses no edge. An edge end within 1e-12 of its length counts as hit, so a
    /// ray through a vertex is not lost between the two edges that share it.
    pub fn ray_exit(&self, origin: [f64; 2], dir: [f64; 2]) -> Option<f64> {
        let mut best: Option<f64> = None;
        for i in 0..self.len() {
            let (a, b) = self.edge(i);
            let (ax, az) = (a[0] - origin[0], a[1] - origin[1]);
            let e = [b[0] - a[0], b[1] - a[1]];
            let den = dir[0] * e[1] - dir[1] * e[0];
            if den.abs() < 1e-300 {
                continue;
            }
            let s = (ax * e[1] - az * e[0]) / den;
            let u = (ax * dir[1] - az * dir[0]) / den;
            if (-1e-12..=1.0 + 1e-12).contains(&u) && s > 0.0 && best.is_none_or(|b| s > b) {
                best = Some(s);
            }
        }
        best
    }

    /// The polygon translated by `d` and scaled about the origin by `s` (x, z separately).
    pub fn transformed(&self, scale: [f64; 2], shift: [f64; 2]) -> Polygon {
        Polygon(self.0.iter().map(|p| [p[0] * scale[0] + shift[0], p[1] * scale[1] + shift[1]]).collect())
    }
}

/// Twice the signed area of the triangle `a b c` (positive counter-clockwise).
pub fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Proper or touching intersection of two closed segments.
pub fn segments_intersect(p0: [f64; 2], p1: [f64; 2], q0: [f64; 2], q1: [f64; 2]) -> bool {
    let d1 = orient(q0, q1, p0);
    let d2 = orient(q0, q1, p1);
    let d3 = orient(p0, p1, q0);
    let d4 = orient(p0, p1, q1);
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0)) && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0)) {
        return true;
    }
    let on = |a: [f64; 2], b: [f64; 2], c: [f64; 2], d: f64| {
        d == 0.0 && c[0] >= a[0].min(b[0]) && c[0] <= a[0].max(b[0]) && c[1] >= a[1].min(b[1]) && c[1] <= a[1].max(b[1])
    };
    on(q0, q1, p0, d1) || on(q0, q1, p1, d2) || on(p0, p1, q0, d3) || on(p0, p1, q1, d4)
}

/// A regular polygon approximating an ellipse with semi-axes `a` (along x) and `b` (along z),
/// centred at `c`, with `n` vertices placed at equal parameter steps.
pub fn ellipse(a: f64, b: f64, c: [f64; 2], n: usize) -> Polygon {
    Polygon(
        (0..n)
            .map(|i| {
                let t = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
                [c[0] + a * t.cos(), c[1] + b * t.sin()]
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rectangle_moments_match_closed_form() {
        // b x h rectangle centred at (1, 2): I about centroid = b h^3 / 12 etc.
        let (b, h) = (0.3, 0.1);
        let r = Polygon(vec![
            [1.0 - b / 2.0, 2.0 - h / 2.0],
            [1.0 + b / 2.0, 2.0 - h / 2.0],
            [1.0 + b / 2.0, 2.0 + h / 2.0],
            [1.0 - b / 2.0, 2.0 + h / 2.0],
        ]);
        let m = r.moments();
        let (ixx, izz, ixz) = m.central();
        assert!((m.a - b * h).abs() < 1e-15);
        assert!((m.centroid()[0] - 1.0).abs() < 1e-13 && (m.centroid()[1] - 2.0).abs() < 1e-13);
        assert!((ixx - h * b.powi(3) / 12.0).abs() < 1e-15); // ∫x'^2 dA
        assert!((izz - b * h.powi(3) / 12.0).abs() < 1e-15);
        assert!(ixz.abs() < 1e-15);
    }

    #[test]
    fn orientation_does_not_change_moments() {
        let e = ellipse(0.02, 0.01, [0.003, -0.001], 64);
        let mut r = e.clone();
        r.0.reverse();
        assert_eq!(e.moments().a.to_bits(), e.moments().a.to_bits());
        assert!((e.moments().zz - r.moments().zz).abs() < 1e-20);
    }

    #[test]
    fn bowtie_is_self_intersecting() {
        let p = Polygon(vec![[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]);
        assert!(matches!(p.validate(), Err(PolygonError::SelfIntersecting(..))));
        assert!(ellipse(1.0, 2.0, [0.0, 0.0], 20).validate().is_ok());
    }

    #[test]
    fn ray_exit_on_a_circle() {
        let c = ellipse(0.01, 0.01, [0.0, 0.0], 400);
        let s = c.ray_exit([0.0, 0.0], [0.3f64.cos(), 0.3f64.sin()]).unwrap();
        assert!((s - 0.01).abs() < 1e-6);
        // from off-centre, and no exit from outside along a ray pointing away
        let s = c.ray_exit([0.002, 0.0], [1.0, 0.0]).unwrap();
        assert!((s - 0.008).abs() < 1e-9);
        assert!(c.ray_exit([0.02, 0.0], [1.0, 0.0]).is_none());
    }

    #[test]
    fn enclosure() {
        let o = ellipse(2.0, 2.0, [0.0, 0.0], 40);
        let i = ellipse(1.0, 1.0, [0.2, 0.0], 40);
        let out = ellipse(1.0, 1.0, [1.5, 0.0], 40);
        assert!(o.encloses(&i));
        assert!(!o.encloses(&out));
        assert!(o.encloses(&o));
    }
}
