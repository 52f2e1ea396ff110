//! Dimension-dependent vector algebra.
//!
//! The engine is written once, generic over [`Dim`], and monomorphised twice
//! ([`Dim2`] for disks in the plane, [`Dim3`] for spheres). The linear type is
//! nalgebra's `Vector2`/`Vector3`; the angular type (angular velocity, torque)
//! is a scalar in 2D (rotation about the out-of-plane axis) and a vector in 3D.
//! See ARCHITECTURE.md for why this beats two source trees here.

use nalgebra::{Vector2, Vector3};
use std::fmt::Debug;
use std::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

/// Arithmetic shared by linear and angular quantities.
pub trait Vector:
    Copy
    + Send
    + Sync
    + Debug
    + PartialEq
    + Default
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<f64, Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + 'static
{
    /// Number of stored components.
    const N: usize;
    fn zero() -> Self;
    fn dot(self, other: Self) -> f64;
    #[inline(always)]
    fn norm2(self) -> f64 {
        self.dot(self)
    }
    #[inline(always)]
    fn norm(self) -> f64 {
        self.norm2().sqrt()
    }
    /// Component `k` (0-based).
    fn get(self, k: usize) -> f64;
    /// Build from components (missing ones are ignored, extra ones must be zero).
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;
    /// The three Cartesian components; 2D quantities pad with zeros in the
    /// positions that the plane does not have (z for vectors, x and y for angular).
    fn to3(self) -> [f64; 3];
    fn is_finite(self) -> bool {
        (0..Self::N).all(|k| self.get(k).is_finite())
    }
    /// The components of `s` laid out flat, `N` per vector (the layout
    /// vectors have in memory).
    fn flat(s: &[Self]) -> &[f64];
    /// [`Vector::flat`], writable.
    fn flat_mut(s: &mut [Self]) -> &mut [f64];
}

impl Vector for f64 {
    const N: usize = 1;
    #[inline(always)]
    fn zero() -> Self {
        0.0
    }
    #[inline(always)]
    fn dot(self, other: Self) -> f64 {
        self * other
    }
    /// |x|: the same number as √(x·x) (the square root of a correctly
    /// rounded square is exact), without the root.
    #[inline(always)]
    fn norm(self) -> f64 {
        self.abs()
    }
    #[inline(always)]
    fn get(self, _k: usize) -> f64 {
        self
    }
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        f(0)
    }
    fn to3(self) -> [f64; 3] {
        [0.0, 0.0, self]
    }
    fn flat(s: &[Self]) -> &[f64] {
        s
    }
    fn flat_mut(s: &mut [Self]) -> &mut [f64] {
        s
    }
}

impl Vector for Vector2<f64> {
    const N: usize = 2;
    #[inline(always)]
    fn zero() -> Self {
        Vector2::zeros()
    }
    #[inline(always)]
    fn dot(self, other: Self) -> f64 {
        self.x * other.x + self.y * other.y
    }
    #[inline(always)]
    fn get(self, k: usize) -> f64 {
        self[k]
    }
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        Vector2::new(f(0), f(1))
    }
    fn to3(self) -> [f64; 3] {
        [self.x, self.y, 0.0]
    }
    fn flat(s: &[Self]) -> &[f64] {
        bytemuck::cast_slice(s)
    }
    fn flat_mut(s: &mut [Self]) -> &mut [f64] {
        bytemuck::cast_slice_mut(s)
    }
}

impl Vector for Vector3<f64> {
    const N: usize = 3;
    #[inline(always)]
    fn zero() -> Self {
        Vector3::zeros()
    }
    #[inline(always)]
    fn dot(self, other: Self) -> f64 {
        self.x * other.x + self.y * other.y + self.z * other.z
    }
    #[inline(always)]
    fn get(self, k: usize) -> f64 {
        self[k]
    }
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        Vector3::new(f(0), f(1), f(2))
    }
    fn to3(self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }
    fn flat(s: &[Self]) -> &[f64] {
        bytemuck::cast_slice(s)
    }
    fn flat_mut(s: &mut [Self]) -> &mut [f64] {
        bytemuck::cast_slice_mut(s)
    }
}

/// A spatial dimension: 2 (disks, rotation about z) or 3 (spheres).
pub trait Dim: Copy + Send + Sync + Debug + Default + 'static {
    const D: usize;
    /// Positions, velocities, forces.
    type V: Vector;
    /// Angular velocities and torques.
    type A: Vector;
    /// ω × v.
    fn cross_av(w: Self::A, v: Self::V) -> Self::V;
    /// a × b (a scalar in 2D).
    fn cross_vv(a: Self::V, b: Self::V) -> Self::A;
    /// The angular vector for a rotation rate `omega` about the unit `axis` (in 2D
    /// only the z component of the axis counts, so an in-plane rotation is `omega`
    /// times the axis' z sign; a 3D axis along x is not representable in 2D).
    fn angular_about(axis: [f64; 3], omega: f64) -> Self::A;
    /// Vector from the first `D` of three components.
    fn vec_from3(c: [f64; 3]) -> Self::V {
        Self::V::from_fn(|k| c[k])
    }
    /// A particle's orientation: a unit complex number ([`Rot2`]) in 2D;
    /// nothing yet in 3D, where only round particles exist (room for a unit
    /// quaternion). `Default` is the identity.
    type Orient: Copy + Send + Sync + Debug + Default + PartialEq + 'static;
    /// How many numbers an orientation stores (a checkpoint keeps them
    /// exactly).
    const ORIENT_DOFS: usize;
    /// The orientation after turning at `w` for `dt`.
    fn turn(o: Self::Orient, w: Self::A, dt: f64) -> Self::Orient;
    /// The body's long axis (its x axis) in the world frame.
    fn body_axis(o: Self::Orient) -> Self::V;
    /// The orientation as an angle about z in (−π, π] (0 in 3D), for output.
    fn orient_angle(o: Self::Orient) -> f64;
    /// The orientation of angle `a` about z (`None` where the dimension
    /// has no orientation yet: 3D).
    fn orient_from_angle(a: f64) -> Option<Self::Orient>;
    /// Append the orientation's `ORIENT_DOFS` numbers to `out`.
    fn orient_dofs(o: Self::Orient, out: &mut Vec<f64>);
    /// The orientation of `ORIENT_DOFS` numbers written by `orient_dofs`.
    fn orient_from_dofs(c: &[f64]) -> Self::Orient;
    /// A triangle-mesh wall in this dimension (3D only; `None` in 2D).
    fn mesh_wall(m: crate::mesh::MeshWall) -> Option<Box<dyn crate::wall::Wall<Self>>>;
}

#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct Dim2;
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct Dim3;

/// A 2D orientation as the unit complex number cos θ + i sin θ: the body
/// axis is read off without a sine (the pair pass needs it for every
/// shaped particle at every step), and a turn is one complex product, as a
/// unit quaternion will be in 3D.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Rot2 {
    pub cos: f64,
    pub sin: f64,
}

impl Default for Rot2 {
    fn default() -> Self {
        Rot2 { cos: 1.0, sin: 0.0 }
    }
}

impl Rot2 {
    pub fn from_angle(a: f64) -> Rot2 {
        let (sin, cos) = a.sin_cos();
        Rot2 { cos, sin }
    }
    /// This orientation turned by the angle `a`, renormalised. A step's
    /// turn is small: below 0.05 rad its cosine and sine are their Taylor
    /// series to the ninth order (truncation below 10⁻¹⁸ relative), above
    /// the library's.
    #[inline(always)]
    pub fn turned(self, a: f64) -> Rot2 {
        let (c, s) = if a.abs() < 0.05 {
            let a2 = a * a;
            (
                1.0 - a2 * (0.5 - a2 * (1.0 / 24.0 - a2 * (1.0 / 720.0 - a2 * (1.0 / 40320.0)))),
                a * (1.0
                    - a2 * (1.0 / 6.0
                        - a2 * (1.0 / 120.0 - a2 * (1.0 / 5040.0 - a2 * (1.0 / 362880.0))))),
            )
        } else {
            large_turn(a)
        };
        let (x, y) = (self.cos * c - self.sin * s, self.sin * c + self.cos * s);
        // one Newton step towards |z| = 1 keeps the rounding from drifting
        let k = 1.5 - 0.5 * (x * x + y * y);
        Rot2 {
            cos: x * k,
            sin: y * k,
        }
    }
}

/// cos and sin of a large turn, out of line: inline, the compiler may
/// evaluate the library's sine for every turn and select (the intrinsics
/// are speculatable), which costs more than the whole series.
#[cold]
#[inline(never)]
fn large_turn(a: f64) -> (f64, f64) {
    let (s, c) = a.sin_cos();
    (c, s)
}

impl Dim for Dim2 {
    const D: usize = 2;
    type V = Vector2<f64>;
    type A = f64;
    type Orient = Rot2;
    const ORIENT_DOFS: usize = 2;
    #[inline(always)]
    fn turn(o: Rot2, w: f64, dt: f64) -> Rot2 {
        o.turned(w * dt)
    }
    #[inline(always)]
    fn body_axis(o: Rot2) -> Vector2<f64> {
        Vector2::new(o.cos, o.sin)
    }
    fn orient_angle(o: Rot2) -> f64 {
        o.sin.atan2(o.cos)
    }
    fn orient_from_angle(a: f64) -> Option<Rot2> {
        Some(Rot2::from_angle(a))
    }
    fn orient_dofs(o: Rot2, out: &mut Vec<f64>) {
        out.extend_from_slice(&[o.cos, o.sin]);
    }
    fn orient_from_dofs(c: &[f64]) -> Rot2 {
        Rot2 {
            cos: c[0],
            sin: c[1],
        }
    }
    #[inline(always)]
    fn cross_av(w: f64, v: Vector2<f64>) -> Vector2<f64> {
        Vector2::new(-w * v.y, w * v.x)
    }
    #[inline(always)]
    fn cross_vv(a: Vector2<f64>, b: Vector2<f64>) -> f64 {
        a.x * b.y - a.y * b.x
    }
    fn angular_about(axis: [f64; 3], omega: f64) -> f64 {
        let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
        if n == 0.0 { 0.0 } else { omega * axis[2] / n }
    }
    fn mesh_wall(_m: crate::mesh::MeshWall) -> Option<Box<dyn crate::wall::Wall<Self>>> {
        None
    }
}

impl Dim for Dim3 {
    const D: usize = 3;
    type V = Vector3<f64>;
    type A = Vector3<f64>;
    type Orient = ();
    const ORIENT_DOFS: usize = 0;
    #[inline(always)]
    fn turn(_o: (), _w: Vector3<f64>, _dt: f64) {}
    fn orient_dofs(_o: (), _out: &mut Vec<f64>) {}
    fn orient_from_dofs(_c: &[f64]) {}
    #[inline(always)]
    fn body_axis(_o: ()) -> Vector3<f64> {
        Vector3::x()
    }
    fn orient_angle(_o: ()) -> f64 {
        0.0
    }
    fn orient_from_angle(_a: f64) -> Option<()> {
        None
    }
    #[inline(always)]
    fn cross_av(w: Vector3<f64>, v: Vector3<f64>) -> Vector3<f64> {
        Vector3::new(
            w.y * v.z - w.z * v.y,
            w.z * v.x - w.x * v.z,
            w.x * v.y - w.y * v.x,
        )
    }
    #[inline(always)]
    fn cross_vv(a: Vector3<f64>, b: Vector3<f64>) -> Vector3<f64> {
        Vector3::new(
            a.y * b.z - a.z * b.y,
            a.z * b.x - a.x * b.z,
            a.x * b.y - a.y * b.x,
        )
    }
    fn angular_about(axis: [f64; 3], omega: f64) -> Vector3<f64> {
        let a = Vector3::new(axis[0], axis[1], axis[2]);
        let n = a.norm();
        if n == 0.0 {
            Vector3::zeros()
        } else {
            a * (omega / n)
        }
    }
    fn mesh_wall(m: crate::mesh::MeshWall) -> Option<Box<dyn crate::wall::Wall<Self>>> {
        Some(Box::new(m))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cross_2d_matches_3d_embedding() {
        let w = 1.7;
        let v = Vector2::new(0.3, -2.0);
        let c2 = Dim2::cross_av(w, v);
        let c3 = Dim3::cross_av(Vector3::new(0.0, 0.0, w), Vector3::new(v.x, v.y, 0.0));
        assert_eq!([c2.x, c2.y], [c3.x, c3.y]);
        assert_eq!(c3.z, 0.0);
        let a = Vector2::new(1.0, 2.0);
        let b = Vector2::new(-3.0, 0.5);
        let z = Dim3::cross_vv(Vector3::new(a.x, a.y, 0.0), Vector3::new(b.x, b.y, 0.0));
        assert_eq!(Dim2::cross_vv(a, b), z.z);
    }
}
