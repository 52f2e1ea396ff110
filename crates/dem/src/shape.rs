//! Particle shapes and their narrow phase.
//!
//! Every particle is a *core segment plus a radius*: a disk (or sphere) has
//! a segment of zero length and radius d/2; a rounded-cap rectangle (rcr,
//! a 2D spherocylinder) has a segment of length L along its body axis and
//! the cap radius R′. Two particles overlap by R′ᵢ + R′ⱼ − dist(segᵢ, segⱼ)
//! (spec C.2). The narrow phase ([`segment_contacts`]) returns one contact
//! point, or two for a *side–side* contact (sides within 2° of parallel with
//! overlapping projections): the ends of the common interval, each a contact
//! with its own history, as contact dynamics' double contact (a single
//! closest point would jump along parallel sides and give wrong torques).

use crate::math::{Dim, Vector};

/// A particle's shape.
#[derive(Copy, Clone, Debug, PartialEq, Default)]
pub enum Shape {
    /// A disk (2D) or sphere (3D) of the particle's radius.
    #[default]
    Round,
    /// A rounded-cap rectangle: a segment of `length` along the body axis
    /// swept by a disk of `cap_radius`.
    Rcr { length: f64, cap_radius: f64 },
}

/// Sides closer to parallel than this make a two-point contact (spec C.2).
pub const SIDE_SIDE_DEGREES: f64 = 2.0;

/// The cosine of [`SIDE_SIDE_DEGREES`]: two axes are near parallel when
/// |cos| of their angle exceeds it (one expression for every kernel).
#[inline(always)]
pub(crate) fn side_side_cos() -> f64 {
    SIDE_SIDE_DEGREES.to_radians().cos()
}

impl Shape {
    /// The core segment's length (0 for round particles).
    pub fn length(&self) -> f64 {
        2.0 * self.half_length()
    }
    /// Half the core segment's length (0 for round particles).
    pub fn half_length(&self) -> f64 {
        match *self {
            Shape::Round => 0.0,
            Shape::Rcr { length, .. } => 0.5 * length,
        }
    }
    /// The radius swept around the core (`radius` for round particles).
    pub fn cap_radius(&self, radius: f64) -> f64 {
        match *self {
            Shape::Round => radius,
            Shape::Rcr { cap_radius, .. } => cap_radius,
        }
    }
    /// Radius of the smallest disk about the centre holding the shape.
    pub fn bounding_radius(&self, radius: f64) -> f64 {
        self.half_length() + self.cap_radius(radius)
    }
    /// Area of an rcr: π R′² + 2 R′ L.
    pub fn rcr_area(length: f64, cap: f64) -> f64 {
        std::f64::consts::PI * cap * cap + 2.0 * cap * length
    }
    /// Polar moment of an rcr's area about its centre (I / areal density):
    /// the rectangle 2R′ × L plus the two half-disks moved to the ends
    /// (spec C.1: 2R′L(L² + 4R′²)/12 + πR′²(R′²/2 + L²/4) + (4/3)R′³L).
    pub fn rcr_polar_moment(length: f64, cap: f64) -> f64 {
        let (l, c) = (length, cap);
        2.0 * c * l * (l * l + 4.0 * c * c) / 12.0
            + std::f64::consts::PI * c * c * (0.5 * c * c + 0.25 * l * l)
            + 4.0 / 3.0 * c * c * c * l
    }
    /// Problems of the shape, if any (a cap radius ≤ 0, a negative length).
    pub fn problem(&self) -> Option<String> {
        match *self {
            Shape::Round => None,
            Shape::Rcr { length, cap_radius } => {
                if !(cap_radius > 0.0 && cap_radius.is_finite()) {
                    Some(format!(
                        "an rcr's cap radius must be > 0 (got {cap_radius})"
                    ))
                } else if !(length >= 0.0 && length.is_finite()) {
                    Some(format!("an rcr's length must be ≥ 0 (got {length})"))
                } else {
                    None
                }
            }
        }
    }
}

/// One contact point between two shapes.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ContactPoint<V> {
    /// Unit normal from j to i.
    pub normal: V,
    /// Overlap (> 0).
    pub delta: f64,
    /// The contact point, midway through the overlap.
    pub point: V,
}

/// The contact points of two particles (at most two).
#[derive(Copy, Clone, Debug, Default)]
pub struct ContactPoints<V> {
    pub points: [Option<ContactPoint<V>>; 2],
    /// A side–side contact: two points (either may be apart right now).
    pub side_side: bool,
}

/// A particle seen by the narrow phase: centre, unit body axis, half segment
/// length, cap radius.
#[derive(Copy, Clone, Debug)]
pub struct Body<V> {
    pub center: V,
    pub axis: V,
    pub half: f64,
    pub cap: f64,
}

#[inline]
fn clamp(s: f64, h: f64) -> f64 {
    s.clamp(-h, h)
}

/// The contact (if any) between the point `p` of body i, of cap `ci`, and
/// the closest point of body j's segment.
#[inline]
fn point_on_segment<D: Dim>(p: D::V, ci: f64, j: &Body<D::V>) -> Option<ContactPoint<D::V>> {
    let u = clamp((p - j.center).dot(j.axis), j.half);
    let q = j.center + j.axis * u;
    let d = p - q;
    let rs = ci + j.cap;
    let d2 = d.norm2();
    if d2 >= rs * rs || d2 == 0.0 {
        return None;
    }
    let dist = d2.sqrt();
    let n = d * (1.0 / dist);
    let delta = rs - dist;
    Some(ContactPoint {
        normal: n,
        delta,
        point: p - n * (ci - 0.5 * delta),
    })
}

/// Squared distance between the core segments of i and j (the exact
/// minimum: [`closest_params`] ends on it).
#[inline]
pub fn segment_distance2<V: Vector>(i: &Body<V>, j: &Body<V>) -> f64 {
    let (s, u) = closest_params(i, j);
    ((i.center + i.axis * s) - (j.center + j.axis * u)).norm2()
}

/// Closest points of segments i and j: (s on i, u on j). Ericson's
/// clamped solution (Real-Time Collision Detection, §5.1.9), then one more
/// round of each parameter's own optimum given the other: steps of
/// coordinate descent on a convex function, which cannot leave its minimum.
#[inline(always)]
fn closest_params<V: Vector>(i: &Body<V>, j: &Body<V>) -> (f64, f64) {
    let r = i.center - j.center;
    let b = i.axis.dot(j.axis);
    let (c, f) = (i.axis.dot(r), j.axis.dot(r));
    let denom = 1.0 - b * b;
    // s minimising |r + s tᵢ − u tⱼ| with u free, then u clamped and s again
    let mut s = if denom > 1e-12 && i.half > 0.0 {
        clamp((b * f - c) / denom, i.half)
    } else {
        0.0
    };
    let mut u = clamp(b * s + f, j.half);
    s = clamp(b * u - c, i.half);
    u = clamp(b * s + f, j.half);
    (s, u)
}

/// The contact points of bodies i and j, ordered in a two-point contact by
/// their position along the axis of `order_by` (the body with the smaller
/// id, so the order does not depend on which of the two is i).
#[inline(always)]
pub fn segment_contacts<D: Dim>(
    i: &Body<D::V>,
    j: &Body<D::V>,
    order_by_i: bool,
) -> ContactPoints<D::V> {
    let mut out = ContactPoints::default();
    if i.half > 0.0 && j.half > 0.0 {
        let b = i.axis.dot(j.axis);
        if b.abs() > side_side_cos() {
            // j's segment projected on i's axis, intersected with i's
            let p0 = (j.center - j.axis * j.half - i.center).dot(i.axis);
            let p1 = (j.center + j.axis * j.half - i.center).dot(i.axis);
            let (lo, hi) = (p0.min(p1).max(-i.half), p0.max(p1).min(i.half));
            if hi > lo {
                out.side_side = true;
                let mut pts = [lo, hi].map(|s| {
                    let p = i.center + i.axis * s;
                    let key = if order_by_i {
                        s
                    } else {
                        (p - j.center).dot(j.axis)
                    };
                    (key, point_on_segment::<D>(p, i.cap, j))
                });
                if pts[1].0 < pts[0].0 {
                    pts.swap(0, 1);
                }
                out.points = [pts[0].1, pts[1].1];
                return out;
            }
        }
    }
    let (s, _) = closest_params(i, j);
    out.points[0] = point_on_segment::<D>(i.center + i.axis * s, i.cap, j);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Dim2;
    use nalgebra::Vector2;

    fn body(x: f64, y: f64, angle: f64, half: f64, cap: f64) -> Body<Vector2<f64>> {
        Body {
            center: Vector2::new(x, y),
            axis: Dim2::body_axis(crate::math::Rot2::from_angle(angle)),
            half,
            cap,
        }
    }

    #[test]
    fn rcr_inertia_matches_numerical_integration() {
        // ∫ r² dA over the rcr, on a fine grid (midpoint rule)
        let (l, c) = (1.4, 0.3);
        let (hx, hy) = (0.5 * l + c, c);
        let n = 2000;
        let (dx, dy) = (2.0 * hx / n as f64, 2.0 * hy / n as f64);
        let (mut area, mut moment) = (0.0, 0.0);
        for a in 0..n {
            let x = -hx + (a as f64 + 0.5) * dx;
            for b in 0..n {
                let y = -hy + (b as f64 + 0.5) * dy;
                let sx = x.clamp(-0.5 * l, 0.5 * l);
                if (x - sx).powi(2) + y * y <= c * c {
                    area += dx * dy;
                    moment += (x * x + y * y) * dx * dy;
                }
            }
        }
        let (a0, i0) = (Shape::rcr_area(l, c), Shape::rcr_polar_moment(l, c));
        assert!((area - a0).abs() / a0 < 1e-4, "{area} vs {a0}");
        assert!((moment - i0).abs() / i0 < 1e-4, "{moment} vs {i0}");
        // a zero-length rcr is a disk: π R⁴ / 2
        let disk = Shape::rcr_polar_moment(0.0, c);
        assert!((disk - std::f64::consts::PI * c.powi(4) / 2.0).abs() < 1e-15);
    }

    #[test]
    fn disks_are_point_segments() {
        let a = body(0.0, 0.0, 0.0, 0.0, 1.0);
        let b = body(1.5, 0.0, 0.3, 0.0, 1.0);
        let c = segment_contacts::<Dim2>(&a, &b, true);
        let p = c.points[0].unwrap();
        assert!(!c.side_side && c.points[1].is_none());
        assert!((p.delta - 0.5).abs() < 1e-15);
        assert_eq!(p.normal, Vector2::new(-1.0, 0.0));
        assert!((p.point - Vector2::new(0.75, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn cap_against_side_touches_at_the_foot_of_the_perpendicular() {
        // an rcr along x at the origin; a disk above its side at x = 0.4
        let a = body(0.0, 0.0, 0.0, 0.7, 0.3);
        let d = body(0.4, 0.5, 0.0, 0.0, 0.25);
        let c = segment_contacts::<Dim2>(&a, &d, true);
        let p = c.points[0].unwrap();
        assert!((p.delta - 0.05).abs() < 1e-14);
        assert!((p.normal - Vector2::new(0.0, -1.0)).norm() < 1e-15);
        assert!((p.point - Vector2::new(0.4, 0.275)).norm() < 1e-14);
        // beyond the end the cap's round: the normal points from the end
        let e = body(1.0, 0.3, 0.0, 0.0, 0.25);
        let q = segment_contacts::<Dim2>(&e, &a, true).points[0].unwrap();
        let r = Vector2::new(0.3, 0.3);
        assert!((q.normal - r / r.norm()).norm() < 1e-15);
        assert!((q.delta - (0.55 - r.norm())).abs() < 1e-15);
    }

    #[test]
    fn crossing_segments_meet_at_their_crossing() {
        let a = body(0.0, 0.0, 0.0, 1.0, 0.1);
        let b = body(0.2, 0.15, std::f64::consts::FRAC_PI_2, 1.0, 0.1);
        let (s, u) = closest_params(&a, &b);
        assert!((s - 0.2).abs() < 1e-15 && (u + 0.15).abs() < 1e-15);
        // segments that cross are at distance 0: no normal, no contact
        assert!(segment_contacts::<Dim2>(&a, &b, true).points[0].is_none());
        // a tilted one whose end hovers above the other's side
        let c = body(0.5, 0.9 + 0.15, 1.0, 0.9 / 1.0f64.sin(), 0.1);
        let p = segment_contacts::<Dim2>(&c, &a, true).points[0].unwrap();
        let end = c.center - c.axis * c.half;
        assert!((end.y - 0.15).abs() < 1e-12);
        assert!((p.delta - 0.05).abs() < 1e-12, "{}", p.delta);
        assert!((p.normal - Vector2::new(0.0, 1.0)).norm() < 1e-12);
    }

    #[test]
    fn segment_distance_is_the_minimum_over_both_segments() {
        // against a fine sampling of both segments (the sampled minimum is
        // at most a grid step above the true one, never below it)
        let mut rng = crate::rng::Rng::new(7);
        let mut rnd = || rng.uniform();
        let steps = 400;
        for case in 0..300 {
            let half = |r: f64| if case % 7 == 0 { 0.0 } else { 0.2 + r };
            // every tenth pair (anti)parallel, the degenerate case
            let ai = std::f64::consts::PI * rnd();
            let aj = if case % 10 == 0 {
                ai + std::f64::consts::PI * (case % 20 == 0) as u8 as f64
            } else {
                std::f64::consts::PI * rnd()
            };
            let a = body(0.0, 0.0, ai, half(rnd()), 0.1);
            let b = body(2.0 * rnd() - 1.0, 2.0 * rnd() - 1.0, aj, half(rnd()), 0.1);
            let d = segment_distance2(&a, &b).sqrt();
            let mut best = f64::INFINITY;
            for p in 0..=steps {
                let pa = a.center + a.axis * (a.half * (2.0 * p as f64 / steps as f64 - 1.0));
                for q in 0..=steps {
                    let pb = b.center + b.axis * (b.half * (2.0 * q as f64 / steps as f64 - 1.0));
                    best = best.min((pa - pb).norm());
                }
            }
            let grid = (a.half + b.half) / steps as f64;
            assert!(
                d <= best + 1e-12,
                "case {case}: {d} above the sampled {best}"
            );
            assert!(
                d >= best - grid - 1e-12,
                "case {case}: {d} below the sampled {best}"
            );
        }
    }

    #[test]
    fn side_side_gives_the_ends_of_the_common_interval() {
        // two parallel rcr, j shifted by 0.5 along x and 0.55 below (δ = 0.05)
        let a = body(0.0, 0.0, 0.0, 0.7, 0.3);
        let b = body(0.5, -0.55, 0.0, 0.7, 0.3);
        let c = segment_contacts::<Dim2>(&a, &b, true);
        assert!(c.side_side);
        let [p, q] = c.points.map(Option::unwrap);
        assert!((p.point.x + 0.2).abs() < 1e-15 && (q.point.x - 0.7).abs() < 1e-15);
        for r in [p, q] {
            assert!((r.delta - 0.05).abs() < 1e-15);
            assert!((r.normal - Vector2::new(0.0, 1.0)).norm() < 1e-15);
        }
        // seen from j (the order follows i's axis when i orders): the same
        // points, same order when ordered by the other body
        let d = segment_contacts::<Dim2>(&b, &a, false);
        let [p2, q2] = d.points.map(Option::unwrap);
        assert!((p2.point.x + 0.2).abs() < 1e-15 && (q2.point.x - 0.7).abs() < 1e-15);
        // antiparallel axes: still side–side, same interval
        let b2 = body(0.5, -0.55, std::f64::consts::PI, 0.7, 0.3);
        let e = segment_contacts::<Dim2>(&a, &b2, true);
        assert!(e.side_side);
        let [p3, q3] = e.points.map(Option::unwrap);
        assert!((p3.point.x + 0.2).abs() < 1e-12 && (q3.point.x - 0.7).abs() < 1e-12);
        // 3° apart: one closest point
        let b3 = body(0.5, -0.55, 3f64.to_radians(), 0.7, 0.3);
        let f = segment_contacts::<Dim2>(&a, &b3, true);
        assert!(!f.side_side && f.points[1].is_none());
    }
}
