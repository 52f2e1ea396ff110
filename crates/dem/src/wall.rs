//! Walls: the [`Wall`] trait and the analytic plane and (inner) cylinder.
//!
//! A wall is a surface made of *features*. The analytic walls (planes,
//! cylinders) have one feature and give at most one contact per particle
//! through [`Wall::probe`] (they are convex from the particle's side); the
//! world keeps that contact in one dense slot per (particle, wall).
//! Walls made of many features — triangle meshes ([`crate::mesh`]) — say so
//! with [`Wall::multi_contact`]: a particle may touch several of their
//! features at once, each contact keyed by (particle, wall, feature) with its
//! own tangential history, which follows the contact to an adjacent feature
//! ([`Wall::adjacent`]). Their candidate features come from
//! [`Wall::candidates`], and a wall whose geometry moves reports how far
//! ([`Wall::moved_since_mark`]) so that the world refreshes the candidates
//! when it has moved skin/2.
//!
//! A surface may move rigidly ([`SurfaceMotion`]): the velocity at the
//! contact point enters the relative velocity, so a rotating drum drags
//! particles without moving its geometry, and a mesh moves its pose.

use crate::checkpoint::{CheckpointError, Decoder, Encoder};
use crate::math::{Dim, Vector};

/// Where a particle touches a wall.
#[derive(Copy, Clone, Debug)]
pub struct WallProbe<D: Dim> {
    /// Overlap (> 0 when touching).
    pub delta: f64,
    /// Unit normal pointing from the wall into the particle.
    pub normal: D::V,
}

/// A contact of a particle with one feature of a multi-contact wall.
#[derive(Copy, Clone, Debug)]
pub struct FeatureProbe<D: Dim> {
    /// The wall's key for the feature (stable while the wall exists).
    pub feature: u64,
    /// Overlap (> 0).
    pub delta: f64,
    /// Unit normal from the wall into the particle.
    pub normal: D::V,
}

/// Rigid motion of a wall surface: rotation with angular velocity `omega`
/// about the axis through `center`, plus a translation velocity.
#[derive(Copy, Clone, Debug)]
pub struct SurfaceMotion<D: Dim> {
    pub center: D::V,
    pub omega: D::A,
    pub velocity: D::V,
}

impl<D: Dim> SurfaceMotion<D> {
    pub fn at_rest() -> Self {
        SurfaceMotion {
            center: D::V::zero(),
            omega: D::A::zero(),
            velocity: D::V::zero(),
        }
    }
    #[inline(always)]
    pub fn velocity_at(&self, x: D::V) -> D::V {
        self.velocity + D::cross_av(self.omega, x - self.center)
    }
}

/// A boundary that particles collide with.
pub trait Wall<D: Dim>: Send + Sync + std::fmt::Debug {
    /// Contact of a particle (centre `x`, radius `r`) with this wall, if touching.
    fn probe(&self, x: D::V, r: f64) -> Option<WallProbe<D>>;
    /// Contacts of a batch of particles: pushes `(index in the batch, probe)`
    /// for each touching one, in increasing index order. One dynamic call per
    /// batch; the default body is compiled per wall type, so `probe` inlines.
    fn probe_batch(&self, x: &[D::V], r: &[f64], hits: &mut Vec<(u32, WallProbe<D>)>) {
        for (k, (&xk, &rk)) in x.iter().zip(r).enumerate() {
            if let Some(p) = self.probe(xk, rk) {
                hits.push((k as u32, p));
            }
        }
    }
    /// Contacts of the particles `cand` (indices into `x` and `r`): pushes
    /// `(position in cand, probe)` for each touching one, in order. One
    /// dynamic call per run of candidates, as [`Wall::probe_batch`].
    fn probe_indexed(
        &self,
        cand: &[u32],
        x: &[D::V],
        r: &[f64],
        hits: &mut Vec<(u32, WallProbe<D>)>,
    ) {
        for (q, &k) in cand.iter().enumerate() {
            if let Some(p) = self.probe(x[k as usize], r[k as usize]) {
                hits.push((q as u32, p));
            }
        }
    }
    /// Velocity of the wall surface at point `x`.
    fn velocity_at(&self, x: D::V) -> D::V;
    /// Move the wall for the step from `t` to `t + dt` (rigid analytic walls: no-op).
    fn advance(&mut self, _t: f64, _dt: f64) {}
    /// Change the surface motion (e.g. start a drum rotating). Default: ignored.
    fn set_motion(&mut self, _m: SurfaceMotion<D>) {}
    /// A short name for diagnostics.
    fn kind(&self) -> &'static str;
    /// Whether a particle may touch several features of this wall at once
    /// (meshes). The world then uses [`Wall::candidates`],
    /// [`Wall::probe_features`] and [`Wall::adjacent`] instead of `probe`.
    fn multi_contact(&self) -> bool {
        false
    }
    /// Features that a particle at `x` may touch before either has moved
    /// skin/2: those within `reach`, pushed in increasing order with their
    /// distance from `x` (a lower bound will do).
    fn candidates(&self, _x: D::V, _reach: f64, _out: &mut Vec<(u32, f64)>) {}
    /// Contacts of a particle (centre `x`, radius `r`) with the candidate
    /// features `cand`, one per touched feature after the wall's own rule
    /// for shared edges and vertices, in increasing feature key order.
    fn probe_features(&self, _x: D::V, _r: f64, _cand: &[u32], _out: &mut Vec<FeatureProbe<D>>) {}
    /// Whether a contact passing from feature `a` to feature `b` keeps its
    /// tangential history (they touch each other).
    fn adjacent(&self, _a: u64, _b: u64) -> bool {
        false
    }
    /// An upper bound of how far any point of the surface has moved since
    /// [`Wall::mark_candidates`] (m); analytic walls never move their geometry.
    fn moved_since_mark(&self) -> f64 {
        0.0
    }
    /// The world has just refreshed this wall's candidates.
    fn mark_candidates(&mut self) {}
    /// Whether the wall moves by the load of its contacts (a servo): the
    /// world then hands it [`Wall::set_load`] after every force evaluation.
    fn wants_load(&self) -> bool {
        false
    }
    /// The summed load of the wall's contacts at the last evaluation.
    fn set_load(&mut self, _load: WallLoad<D>) {}
    /// Change how the wall is driven (a [`ControlledPlane`]); `false` where
    /// the wall has no control.
    fn set_control(&mut self, _c: WallControl) -> bool {
        false
    }
    /// A plane wall's current point and unit normal (`None` otherwise).
    fn plane(&self) -> Option<(D::V, D::V)> {
        None
    }
    /// Write the wall's state (geometry and motion: everything `advance`
    /// and `set_motion` can change) into a checkpoint.
    fn save_state(&self, e: &mut Encoder);
    /// Read back what [`Wall::save_state`] wrote.
    fn restore_state(&mut self, d: &mut Decoder<'_>) -> Result<(), CheckpointError>;
}

impl<D: Dim> SurfaceMotion<D> {
    pub fn save(&self, e: &mut Encoder) {
        e.vector(self.center);
        e.vector(self.omega);
        e.vector(self.velocity);
    }
    pub fn restore(d: &mut Decoder<'_>) -> Result<Self, CheckpointError> {
        Ok(SurfaceMotion {
            center: d.vector("wall motion")?,
            omega: d.vector("wall motion")?,
            velocity: d.vector("wall motion")?,
        })
    }
}

/// Infinite plane through `point`; particles live on the side `normal` points to.
#[derive(Clone, Debug)]
pub struct Plane<D: Dim> {
    pub point: D::V,
    pub normal: D::V,
    pub motion: SurfaceMotion<D>,
}

impl<D: Dim> Plane<D> {
    pub fn new(point: D::V, normal: D::V) -> Self {
        let n = normal * (1.0 / normal.norm());
        Plane {
            point,
            normal: n,
            motion: SurfaceMotion::at_rest(),
        }
    }
}

impl<D: Dim> Wall<D> for Plane<D> {
    fn plane(&self) -> Option<(D::V, D::V)> {
        Some((self.point, self.normal))
    }
    #[inline]
    fn probe(&self, x: D::V, r: f64) -> Option<WallProbe<D>> {
        let h = (x - self.point).dot(self.normal);
        let delta = r - h;
        (delta > 0.0).then_some(WallProbe {
            delta,
            normal: self.normal,
        })
    }
    fn velocity_at(&self, x: D::V) -> D::V {
        self.motion.velocity_at(x)
    }
    fn set_motion(&mut self, m: SurfaceMotion<D>) {
        self.motion = m;
    }
    fn kind(&self) -> &'static str {
        "plane"
    }
    fn save_state(&self, e: &mut Encoder) {
        e.vector(self.point);
        e.vector(self.normal);
        self.motion.save(e);
    }
    fn restore_state(&mut self, d: &mut Decoder<'_>) -> Result<(), CheckpointError> {
        self.point = d.vector("plane")?;
        self.normal = d.vector("plane")?;
        self.motion = SurfaceMotion::restore(d)?;
        Ok(())
    }
}

/// The load of a wall's contacts at one force evaluation, summed over the
/// particles in storage order (the same for any thread count).
#[derive(Copy, Clone, Debug, Default)]
pub struct WallLoad<D: Dim> {
    /// Sum of the contact forces on the particles (the wall feels −force).
    pub force: D::V,
    /// Number of contact points.
    pub contacts: u32,
    /// Sum of the contacts' normal stiffness k_n (N/m).
    pub stiffness: f64,
    /// Extent of all particles (bounding radii included) along each axis:
    /// the span that a stress-controlled wall loads.
    pub extent: [f64; 3],
}

/// How a [`ControlledPlane`] moves along its normal.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum WallControl {
    /// At `velocity` (m/s) along the normal: > 0 moves into the particles.
    Velocity(f64),
    /// Holding the normal `stress` (N/m in 2D, Pa in 3D; compression > 0)
    /// on the span of the particles, as a proportional–integral servo: the
    /// wall moves at u + (F₀ − F)/(K τ), with F₀ = stress × span, F the
    /// normal load, K the wall contacts' summed stiffness and τ =
    /// `response` (s). (K exceeds the packing's stiffness by about L/d̄,
    /// so the stress settles in about τ L/d̄; a smaller K, the packing's
    /// affine estimate, chattered: the wall's own contacts answer within a
    /// step with the full K.)
    /// u integrates the proportional speed over the time `integral` × τ
    /// (0: no integral term), so that a wall that must keep moving (the
    /// lateral wall of a biaxial test) does so without a standing stress
    /// error; `retreat` (1/s) is a feed-forward strain rate at which the
    /// wall backs away, in proportion to the particles' extent along the
    /// normal (a biaxial test's volume-keeping estimate of the lateral
    /// wall's motion, which the integral term then corrects). The
    /// correction (proportional and integral) is capped at `max_speed` and
    /// the feed-forward comes on top of it: a lateral wall that must back
    /// away at the test's rate keeps its whole correction range (capping
    /// the sum pinned a biaxial test's wall at its volume-keeping speed
    /// whenever that speed reached the cap, and a dilating packing was
    /// squeezed to many times σ₀). At `max_speed` towards the particles
    /// when untouched.
    ///
    /// The target is at most `max_contact_force` per contact point (N;
    /// `f64::INFINITY`: no cap): a wall that touches a few particles of a
    /// loose packing asks them for their share of σ × span, not for all of
    /// it. (Without the cap a compaction wall pressed its whole load onto
    /// the first particles it met; at κ = 10³ that is an overlap of 40 %
    /// of a thin rcr's cap, whose release shot the particle through the
    /// gas — the Azéma quick profile's blow-up.)
    Stress {
        stress: f64,
        response: f64,
        integral: f64,
        retreat: f64,
        max_speed: f64,
        max_contact_force: f64,
    },
    /// At the strain rate `rate` (1/s) of the particles' extent along the
    /// normal: speed = rate × extent (ε̇ = ẏ/y constant, spec C.2's top
    /// wall). Normal along an axis.
    StrainRate(f64),
}

/// A plane (a line in 2D) whose position is driven along its normal: by a
/// set velocity, or by a stress servo reading its contacts' summed load
/// (spec C.2: the biaxial box's top wall at constant velocity, its right
/// wall at σ₀). The normal must be along an axis for stress control (the
/// span is the particles' extent across it).
#[derive(Clone, Debug)]
pub struct ControlledPlane<D: Dim> {
    pub plane: Plane<D>,
    pub control: WallControl,
    /// Current speed along the normal (m/s).
    pub speed: f64,
    /// Displacement since the candidates were last refreshed (m).
    moved: f64,
    /// The stress servo's integral term (m/s) and the last step's Δt.
    drift: f64,
    dt: f64,
}

impl<D: Dim> ControlledPlane<D> {
    /// The wall; `None` when stress control has a normal off the axes.
    pub fn new(point: D::V, normal: D::V, control: WallControl) -> Option<Self> {
        let plane = Plane::<D>::new(point, normal);
        let axis_aligned = (0..D::D).any(|k| plane.normal.get(k).abs() == 1.0);
        if !matches!(control, WallControl::Velocity(_)) && !axis_aligned {
            return None;
        }
        let speed = match control {
            WallControl::Velocity(v) => v,
            _ => 0.0,
        };
        Some(ControlledPlane {
            plane,
            control,
            speed,
            moved: 0.0,
            drift: 0.0,
            dt: 0.0,
        })
    }
    /// The span the stress acts on: the extent across the normal (2D), the
    /// product of the two extents across it (3D).
    fn span(&self, extent: [f64; 3]) -> f64 {
        let axis = self.axis();
        (0..D::D)
            .filter(|&k| k != axis)
            .map(|k| extent[k])
            .product()
    }
}

impl<D: Dim> ControlledPlane<D> {
    /// The axis the normal is along.
    fn axis(&self) -> usize {
        (0..D::D)
            .find(|&k| self.plane.normal.get(k).abs() == 1.0)
            .unwrap_or(0)
    }
}

impl<D: Dim> Wall<D> for ControlledPlane<D> {
    #[inline]
    fn probe(&self, x: D::V, r: f64) -> Option<WallProbe<D>> {
        self.plane.probe(x, r)
    }
    fn velocity_at(&self, _x: D::V) -> D::V {
        self.plane.normal * self.speed
    }
    fn advance(&mut self, _t: f64, dt: f64) {
        self.dt = dt;
        self.plane.point += self.plane.normal * (self.speed * dt);
        self.moved += (self.speed * dt).abs();
    }
    fn kind(&self) -> &'static str {
        "controlled plane"
    }
    fn moved_since_mark(&self) -> f64 {
        self.moved
    }
    fn mark_candidates(&mut self) {
        self.moved = 0.0;
    }
    fn wants_load(&self) -> bool {
        !matches!(self.control, WallControl::Velocity(_))
    }
    fn set_load(&mut self, load: WallLoad<D>) {
        if let WallControl::StrainRate(rate) = self.control {
            self.speed = rate * load.extent[self.axis()];
        }
        if let WallControl::Stress {
            stress,
            response,
            integral,
            retreat,
            max_speed,
            max_contact_force,
        } = self.control
        {
            let feed = -retreat * load.extent[self.axis()];
            let target =
                (stress * self.span(load.extent)).min(max_contact_force * load.contacts as f64);
            let normal_load = load.force.dot(self.plane.normal);
            self.speed = if load.contacts == 0 || load.stiffness <= 0.0 {
                max_speed
            } else {
                let p = (target - normal_load) / (load.stiffness * response);
                if integral > 0.0 {
                    self.drift = (self.drift + p * self.dt / (integral * response))
                        .clamp(-max_speed, max_speed);
                }
                feed + (self.drift + p).clamp(-max_speed, max_speed)
            };
        }
    }
    fn set_control(&mut self, c: WallControl) -> bool {
        self.control = c;
        if let WallControl::Velocity(v) = c {
            self.speed = v;
        }
        true
    }
    fn plane(&self) -> Option<(D::V, D::V)> {
        Some((self.plane.point, self.plane.normal))
    }
    fn save_state(&self, e: &mut Encoder) {
        e.vector(self.plane.point);
        e.vector(self.plane.normal);
        match self.control {
            WallControl::Velocity(v) => {
                e.u64(0);
                e.f64(v);
            }
            WallControl::Stress {
                stress,
                response,
                integral,
                retreat,
                max_speed,
                max_contact_force,
            } => {
                e.u64(1);
                e.f64(stress);
                e.f64(response);
                e.f64(integral);
                e.f64(retreat);
                e.f64(max_speed);
                e.f64(max_contact_force);
            }
            WallControl::StrainRate(rate) => {
                e.u64(2);
                e.f64(rate);
            }
        }
        e.f64(self.speed);
        e.f64(self.moved);
        e.f64(self.drift);
        e.f64(self.dt);
    }
    fn restore_state(&mut self, d: &mut Decoder<'_>) -> Result<(), CheckpointError> {
        self.plane.point = d.vector("controlled plane")?;
        self.plane.normal = d.vector("controlled plane")?;
        self.control = match d.u64("controlled plane")? {
            0 => WallControl::Velocity(d.f64("controlled plane")?),
            2 => WallControl::StrainRate(d.f64("controlled plane")?),
            _ => WallControl::Stress {
                stress: d.f64("controlled plane")?,
                response: d.f64("controlled plane")?,
                integral: d.f64("controlled plane")?,
                retreat: d.f64("controlled plane")?,
                max_speed: d.f64("controlled plane")?,
                max_contact_force: d.f64("controlled plane")?,
            },
        };
        self.speed = d.f64("controlled plane")?;
        self.moved = d.f64("controlled plane")?;
        self.drift = d.f64("controlled plane")?;
        self.dt = d.f64("controlled plane")?;
        Ok(())
    }
}

/// Inner surface of a circular cylinder (3D) or a circle (2D) of radius
/// `radius` about the axis through `point` along `axis` (ignored in 2D).
/// Particles live inside; the normal points towards the axis.
#[derive(Clone, Debug)]
pub struct Cylinder<D: Dim> {
    pub point: D::V,
    /// Unit axis (3D); zero in 2D, where the "axis" is the out-of-plane one.
    pub axis: D::V,
    pub radius: f64,
    pub motion: SurfaceMotion<D>,
}

impl<D: Dim> Cylinder<D> {
    pub fn new(point: D::V, axis: D::V, radius: f64) -> Self {
        let a = if D::D == 2 || axis.norm2() == 0.0 {
            D::V::zero()
        } else {
            axis * (1.0 / axis.norm())
        };
        Cylinder {
            point,
            axis: a,
            radius,
            motion: SurfaceMotion::at_rest(),
        }
    }
    /// Rotate the surface about its own axis at `omega` rad/s (right-handed about `axis`).
    pub fn rotating(mut self, axis3: [f64; 3], omega: f64) -> Self {
        self.motion = SurfaceMotion {
            center: self.point,
            omega: D::angular_about(axis3, omega),
            velocity: D::V::zero(),
        };
        self
    }
}

impl<D: Dim> Wall<D> for Cylinder<D> {
    #[inline]
    fn probe(&self, x: D::V, r: f64) -> Option<WallProbe<D>> {
        let d = x - self.point;
        let radial = d - self.axis * d.dot(self.axis);
        let rho2 = radial.norm2();
        let inner = self.radius - r;
        if inner > 0.0 && rho2 < inner * inner {
            return None;
        }
        let rho = rho2.sqrt();
        let delta = r + rho - self.radius;
        if delta <= 0.0 || rho == 0.0 {
            return None;
        }
        Some(WallProbe {
            delta,
            normal: radial * (-1.0 / rho),
        })
    }
    fn velocity_at(&self, x: D::V) -> D::V {
        self.motion.velocity_at(x)
    }
    fn set_motion(&mut self, m: SurfaceMotion<D>) {
        self.motion = m;
    }
    fn kind(&self) -> &'static str {
        "cylinder"
    }
    fn save_state(&self, e: &mut Encoder) {
        e.vector(self.point);
        e.vector(self.axis);
        e.f64(self.radius);
        self.motion.save(e);
    }
    fn restore_state(&mut self, d: &mut Decoder<'_>) -> Result<(), CheckpointError> {
        self.point = d.vector("cylinder")?;
        self.axis = d.vector("cylinder")?;
        self.radius = d.f64("cylinder")?;
        self.motion = SurfaceMotion::restore(d)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{Dim2, Dim3};
    use nalgebra::{Vector2, Vector3};

    #[test]
    fn plane_overlap_and_normal() {
        let p = Plane::<Dim3>::new(Vector3::zeros(), Vector3::new(0.0, 0.0, 2.0));
        let c = p.probe(Vector3::new(1.0, 2.0, 0.3), 0.5).unwrap();
        assert!((c.delta - 0.2).abs() < 1e-15);
        assert_eq!(c.normal, Vector3::new(0.0, 0.0, 1.0));
        assert!(p.probe(Vector3::new(0.0, 0.0, 0.6), 0.5).is_none());
    }

    #[test]
    fn cylinder_overlap_normal_and_surface_speed() {
        let c = Cylinder::<Dim3>::new(Vector3::zeros(), Vector3::new(1.0, 0.0, 0.0), 0.04)
            .rotating([1.0, 0.0, 0.0], 10.0);
        let x = Vector3::new(0.3, 0.0, -0.0395);
        let pr = c.probe(x, 0.001).unwrap();
        assert!((pr.delta - 0.0005).abs() < 1e-15);
        assert!((pr.normal - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-15);
        // surface point at the bottom moves along +y for rotation about +x
        let v = c.velocity_at(Vector3::new(0.3, 0.0, -0.04));
        assert!((v - Vector3::new(0.0, 0.4, 0.0)).norm() < 1e-15);
        let c2 = Cylinder::<Dim2>::new(Vector2::zeros(), Vector2::zeros(), 1.0)
            .rotating([0.0, 0.0, 1.0], 2.0);
        let v2 = c2.velocity_at(Vector2::new(0.0, -1.0));
        assert!((v2 - Vector2::new(2.0, 0.0)).norm() < 1e-15);
    }

    /// The speed that the right wall of a box of extent 2 × 1 m under
    /// `control` sets for a normal load (N) on some contacts of summed
    /// stiffness 8 N/m.
    fn servo_speeds(control: WallControl) -> impl FnMut(f64, u32) -> f64 {
        let mut w =
            ControlledPlane::<Dim2>::new(Vector2::new(2.0, 0.0), Vector2::new(-1.0, 0.0), control)
                .unwrap();
        move |load, contacts| {
            w.set_load(WallLoad {
                force: Vector2::new(-load, 0.0),
                contacts,
                stiffness: 8.0,
                extent: [2.0, 1.0, 0.0],
            });
            w.speed
        }
    }

    #[test]
    fn a_stress_servo_caps_its_correction_not_its_feed_forward() {
        // the right wall of a box of extent 2 × 1 m: σ = 10 N/m on the
        // 1 m span, K τ = 4 N s/m, feed-forward 1/s × 2 m = 2 m/s backing
        // away, twice the cap of 1 m/s
        let control = WallControl::Stress {
            stress: 10.0,
            response: 0.5,
            integral: 0.0,
            retreat: 1.0,
            max_speed: 1.0,
            max_contact_force: f64::INFINITY,
        };
        let mut speed_at = servo_speeds(control);
        // on target: the feed-forward alone, though beyond the cap
        assert_eq!(speed_at(10.0, 3), -2.0);
        // 2 N under: (10 − 8)/4 = 0.5 m/s of correction towards the packing
        assert_eq!(speed_at(8.0, 3), -1.5);
        // far over or under: the correction at its cap, on top of the feed
        assert_eq!(speed_at(1e3, 3), -3.0);
        assert_eq!(speed_at(0.0, 3), -1.0);
        // untouched: towards the particles at the cap
        assert_eq!(speed_at(0.0, 0), 1.0);
    }

    #[test]
    fn a_stress_servo_asks_each_contact_for_at_most_its_cap() {
        // σ × span = 10 N, but three contacts of at most 2 N: the target
        // is 6 N, and a load of 6 N holds the wall still
        let control = WallControl::Stress {
            stress: 10.0,
            response: 0.5,
            integral: 0.0,
            retreat: 0.0,
            max_speed: 1.0,
            max_contact_force: 2.0,
        };
        let mut speed_at = servo_speeds(control);
        assert_eq!(speed_at(6.0, 3), 0.0);
        // (6 − 4)/4: towards the particles at 0.5 m/s
        assert_eq!(speed_at(4.0, 3), 0.5);
        // with six contacts the cap (12 N) is above σ × span: 10 N holds
        assert_eq!(speed_at(10.0, 6), 0.0);
    }
}
