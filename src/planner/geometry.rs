//! Convex obstacle geometry: support functions, signed distances and the
//! vertices of polyhedra.
//!
//! For a convex set `O` with support function `h(n) = max_{x in O} n . x`,
//! the signed distance is `sd(p) = max_{|n| = 1} (n . p - h(n))` (negative
//! inside), so for any unit `n`, `n . p - h(n) <= sd(p)`: the planner's
//! separating half-spaces and the certificate's lower bounds both use this.

use nalgebra::{Matrix3, Vector3};

use super::types::Shape;

type V3 = Vector3<f64>;

/// A shape prepared for geometric queries.
#[derive(Debug, Clone)]
pub struct Body {
    /// The shape.
    pub shape: Shape,
    /// Polyhedron vertices (empty for other shapes).
    vertices: Vec<V3>,
    /// Polyhedron edges as vertex index pairs.
    edges: Vec<(usize, usize)>,
}

/// Enumerates the vertices of `{p : n_j . p <= o_j}` (tolerance 1e-9) with
/// the indices of the half-spaces tight at each vertex.
pub fn polyhedron_vertices(normals: &[V3], offsets: &[f64]) -> Vec<(V3, Vec<usize>)> {
    let m = normals.len();
    let mut out: Vec<(V3, Vec<usize>)> = Vec::new();
    let scale = offsets.iter().fold(1.0_f64, |a, o| a.max(o.abs()));
    let tol = 1e-9 * scale;
    for i in 0..m {
        for j in (i + 1)..m {
            for k in (j + 1)..m {
                let a = Matrix3::from_rows(&[
                    normals[i].transpose(),
                    normals[j].transpose(),
                    normals[k].transpose(),
                ]);
                if a.determinant().abs() < 1e-10 {
                    continue;
                }
                let Some(inv) = a.try_inverse() else { continue };
                let v = inv * V3::new(offsets[i], offsets[j], offsets[k]);
                if !v.iter().all(|x| x.is_finite()) {
                    continue;
                }
                if normals
                    .iter()
                    .zip(offsets)
                    .any(|(n, &o)| n.dot(&v) > o + tol)
                {
                    continue;
                }
                if out.iter().any(|(w, _)| (w - v).norm() <= tol) {
                    continue;
                }
                let tight: Vec<usize> = (0..m)
                    .filter(|&q| (normals[q].dot(&v) - offsets[q]).abs() <= tol)
                    .collect();
                out.push((v, tight));
            }
        }
    }
    out
}

/// True when the recession cone `{d : n_j . d <= 0}` contains a non-zero
/// direction along an intersection of two facet planes (for a polyhedron
/// with vertices: unbounded iff so).
pub fn polyhedron_unbounded(normals: &[V3]) -> bool {
    for i in 0..normals.len() {
        for j in (i + 1)..normals.len() {
            let d = normals[i].cross(&normals[j]);
            if d.norm() < 1e-9 {
                continue;
            }
            let d = d.normalize();
            for dir in [d, -d] {
                if normals.iter().all(|n| n.dot(&dir) <= 1e-12) {
                    return true;
                }
            }
        }
    }
    false
}

fn any_perpendicular(a: &V3) -> V3 {
    let c = if a.x.abs() < 0.9 { V3::x() } else { V3::y() };
    a.cross(&c).normalize()
}

fn closest_on_segment(p: &V3, a: &V3, b: &V3) -> V3 {
    let d = b - a;
    let l2 = d.norm_squared();
    if l2 == 0.0 {
        return *a;
    }
    let t = ((p - a).dot(&d) / l2).clamp(0.0, 1.0);
    a + d * t
}

impl Body {
    /// Prepares a shape (enumerates polyhedron vertices and edges).
    pub fn new(shape: Shape) -> Self {
        let (vertices, edges) = match &shape {
            Shape::Polyhedron { normals, offsets } => {
                let vs = polyhedron_vertices(normals, offsets);
                let mut edges = Vec::new();
                for a in 0..vs.len() {
                    for b in (a + 1)..vs.len() {
                        let shared = vs[a].1.iter().filter(|q| vs[b].1.contains(q)).count();
                        if shared >= 2 {
                            edges.push((a, b));
                        }
                    }
                }
                (vs.into_iter().map(|(v, _)| v).collect(), edges)
            }
            _ => (Vec::new(), Vec::new()),
        };
        Self {
            shape,
            vertices,
            edges,
        }
    }

    /// Polyhedron vertices (empty for other shapes).
    pub fn vertices(&self) -> &[V3] {
        &self.vertices
    }

    /// A representative interior point (centre, or vertex centroid).
    pub fn center(&self) -> V3 {
        match &self.shape {
            Shape::Sphere { center, .. } => *center,
            Shape::Cylinder { point, .. } => *point,
            Shape::Box { min, max } => 0.5 * (min + max),
            Shape::Polyhedron { .. } => {
                self.vertices.iter().fold(V3::zeros(), |a, v| a + v)
                    / self.vertices.len().max(1) as f64
            }
        }
    }

    /// Axis of an infinite cylinder (normals of separating planes must be
    /// perpendicular to it).
    pub fn infinite_axis(&self) -> Option<V3> {
        match &self.shape {
            Shape::Cylinder {
                axis, length: None, ..
            } => Some(*axis),
            _ => None,
        }
    }

    /// Projects a direction onto the admissible normals (perpendicular to an
    /// infinite axis) and normalises it; `None` if it vanishes.
    pub fn admissible_normal(&self, n: V3) -> Option<V3> {
        let n = match self.infinite_axis() {
            Some(a) => n - a * a.dot(&n),
            None => n,
        };
        let l = n.norm();
        (l > 1e-12).then(|| n / l)
    }

    /// Support function `h(n) = max_{x in O} n . x` for a unit `n`, m
    /// (for an infinite cylinder `n` must be perpendicular to the axis; the
    /// axial component is ignored).
    pub fn support(&self, n: &V3) -> f64 {
        match &self.shape {
            Shape::Sphere { center, radius } => n.dot(center) + radius,
            Shape::Cylinder {
                point,
                axis,
                radius,
                length,
            } => {
                let along = n.dot(axis);
                let perp = (n - axis * along).norm();
                n.dot(point) + radius * perp + length.map_or(0.0, |l| 0.5 * l * along.abs())
            }
            Shape::Box { min, max } => {
                let c = 0.5 * (min + max);
                let h = 0.5 * (max - min);
                n.dot(&c) + h.x * n.x.abs() + h.y * n.y.abs() + h.z * n.z.abs()
            }
            Shape::Polyhedron { .. } => self
                .vertices
                .iter()
                .map(|v| n.dot(v))
                .fold(f64::NEG_INFINITY, f64::max),
        }
    }

    /// Signed distance from `p` to the surface (negative inside), m, and the
    /// unit outward direction of steepest increase.
    pub fn signed_distance(&self, p: &V3) -> (f64, V3) {
        match &self.shape {
            Shape::Sphere { center, radius } => {
                let d = p - center;
                let l = d.norm();
                let g = if l > 0.0 { d / l } else { V3::z() };
                (l - radius, g)
            }
            Shape::Cylinder {
                point,
                axis,
                radius,
                length,
            } => {
                let d = p - point;
                let along = d.dot(axis);
                let perp = d - axis * along;
                let rho = perp.norm();
                let er = if rho > 0.0 {
                    perp / rho
                } else {
                    any_perpendicular(axis)
                };
                match length {
                    None => (rho - radius, er),
                    Some(l) => {
                        let dx = rho - radius;
                        let dy = along.abs() - 0.5 * l;
                        let ea = axis * if along >= 0.0 { 1.0 } else { -1.0 };
                        if dx <= 0.0 && dy <= 0.0 {
                            if dx >= dy { (dx, er) } else { (dy, ea) }
                        } else {
                            let (ox, oy) = (dx.max(0.0), dy.max(0.0));
                            let s = (ox * ox + oy * oy).sqrt();
                            (s, (er * ox + ea * oy) / s)
                        }
                    }
                }
            }
            Shape::Box { min, max } => {
                let c = 0.5 * (min + max);
                let h = 0.5 * (max - min);
                let d = p - c;
                let q = V3::new(d.x.abs() - h.x, d.y.abs() - h.y, d.z.abs() - h.z);
                let sgn = V3::new(d.x.signum(), d.y.signum(), d.z.signum());
                if q.x <= 0.0 && q.y <= 0.0 && q.z <= 0.0 {
                    let i = q.imax();
                    let mut g = V3::zeros();
                    g[i] = if d[i] >= 0.0 { 1.0 } else { -1.0 };
                    (q[i], g)
                } else {
                    let o = q.map(|v| v.max(0.0));
                    let s = o.norm();
                    (s, o.component_mul(&sgn) / s)
                }
            }
            Shape::Polyhedron { normals, offsets } => {
                let (j, worst) = normals
                    .iter()
                    .zip(offsets)
                    .map(|(n, o)| n.dot(p) - o)
                    .enumerate()
                    .fold(
                        (0, f64::NEG_INFINITY),
                        |b, (i, v)| if v > b.1 { (i, v) } else { b },
                    );
                if worst <= 0.0 {
                    return (worst, normals[j]);
                }
                // Outside: exact distance to the nearest face, edge or vertex.
                let mut best = f64::INFINITY;
                let mut best_q = *p;
                let tol = 1e-9 * offsets.iter().fold(1.0_f64, |a, o| a.max(o.abs()));
                for (n, o) in normals.iter().zip(offsets) {
                    let q = p - n * (n.dot(p) - o);
                    if normals
                        .iter()
                        .zip(offsets)
                        .all(|(m, b)| m.dot(&q) <= b + tol)
                    {
                        let dd = (p - q).norm();
                        if dd < best {
                            best = dd;
                            best_q = q;
                        }
                    }
                }
                for &(a, b) in &self.edges {
                    let q = closest_on_segment(p, &self.vertices[a], &self.vertices[b]);
                    let dd = (p - q).norm();
                    if dd < best {
                        best = dd;
                        best_q = q;
                    }
                }
                for v in &self.vertices {
                    let dd = (p - v).norm();
                    if dd < best {
                        best = dd;
                        best_q = *v;
                    }
                }
                let g = if best > 0.0 {
                    (p - best_q) / best
                } else {
                    normals[j]
                };
                (best, g)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube() -> Shape {
        let normals = vec![V3::x(), -V3::x(), V3::y(), -V3::y(), V3::z(), -V3::z()];
        Shape::Polyhedron {
            normals,
            offsets: vec![1.0; 6],
        }
    }

    #[test]
    fn polyhedron_cube_matches_box() {
        let poly = Body::new(cube());
        assert_eq!(poly.vertices().len(), 8);
        let bx = Body::new(Shape::Box {
            min: V3::new(-1.0, -1.0, -1.0),
            max: V3::new(1.0, 1.0, 1.0),
        });
        for p in [
            V3::new(3.0, 0.2, -0.1),
            V3::new(2.0, 2.0, 2.0),
            V3::new(0.5, 0.1, 0.0),
            V3::new(1.5, -2.0, 0.3),
        ] {
            let (a, _) = poly.signed_distance(&p);
            let (b, _) = bx.signed_distance(&p);
            assert!((a - b).abs() < 1e-12, "{p:?}: {a} vs {b}");
        }
        let n = V3::new(1.0, 2.0, -2.0).normalize();
        assert!((poly.support(&n) - bx.support(&n)).abs() < 1e-12);
        assert!(polyhedron_unbounded(&[
            V3::x(),
            -V3::x(),
            V3::y(),
            -V3::y(),
            V3::z()
        ]));
        assert!(!polyhedron_unbounded(&[
            V3::x(),
            -V3::x(),
            V3::y(),
            -V3::y(),
            V3::z(),
            -V3::z()
        ]));
    }

    #[test]
    fn support_lower_bounds_signed_distance() {
        let bodies = [
            Body::new(Shape::Sphere {
                center: V3::new(0.5, 0.5, 0.5),
                radius: 0.5,
            }),
            Body::new(Shape::Cylinder {
                point: V3::zeros(),
                axis: V3::new(0.0, 0.6, 0.8),
                radius: 0.3,
                length: Some(1.0),
            }),
            Body::new(cube()),
        ];
        for b in &bodies {
            for p in [
                V3::new(2.0, 0.1, 0.3),
                V3::new(0.1, 0.2, 0.3),
                V3::new(-1.0, 2.0, 0.5),
            ] {
                let (sd, g) = b.signed_distance(&p);
                // the gradient direction attains the bound (up to rounding)
                assert!(
                    (g.dot(&p) - b.support(&g) - sd).abs() < 1e-9,
                    "{:?} {p:?}",
                    b.shape
                );
                for n in [V3::x(), V3::new(1.0, -1.0, 0.5).normalize()] {
                    assert!(n.dot(&p) - b.support(&n) <= sd + 1e-12);
                }
            }
        }
    }
}
