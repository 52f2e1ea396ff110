//! Four f64 lanes: the numbers of four independent pairs side by side, for
//! kernels that evaluate four pairs at once (`world::shaped`, the rcr pairs;
//! `world::round_lanes`, the touching pairs of a round 3D world).
//!
//! Every operation is the scalar operation applied lane by lane, written as a
//! plain loop over four lanes so that the compiler turns it into one vector
//! instruction (AVX2's 4 lanes in the `isa::best` builds, SSE2's 2 lanes
//! twice in the baseline build). Addition, subtraction, multiplication,
//! division and the square root are IEEE-754 correctly rounded in every
//! lane as in scalar code, and no operation is fused (no FMA is enabled),
//! so a lane holds exactly the bits the scalar code computes for its pair.
//! Branches become [`F4::select`] on a mask: both sides are computed in
//! every lane and the mask keeps one, so a lane where a side is undefined
//! (a division by zero in a branch the pair does not take) costs nothing
//! but the wasted arithmetic.

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};
use std::sync::atomic::{AtomicBool, Ordering};

/// Four f64 lanes.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
#[repr(align(32))]
pub struct F4(pub [f64; 4]);

/// Four lane conditions, each all ones (true) or all zeros (false), as a
/// vector comparison leaves them: selecting with them is a bitwise blend.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
#[repr(align(32))]
pub struct M4(pub [u64; 4]);

impl F4 {
    #[inline(always)]
    pub fn splat(x: f64) -> F4 {
        F4([x; 4])
    }
    #[inline(always)]
    pub fn from_fn(f: impl FnMut(usize) -> f64) -> F4 {
        F4(std::array::from_fn(f))
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> F4 {
        F4([f(self.0[0]), f(self.0[1]), f(self.0[2]), f(self.0[3])])
    }
    #[inline(always)]
    fn zip(self, o: F4, f: impl Fn(f64, f64) -> f64) -> F4 {
        F4([
            f(self.0[0], o.0[0]),
            f(self.0[1], o.0[1]),
            f(self.0[2], o.0[2]),
            f(self.0[3], o.0[3]),
        ])
    }
    #[inline(always)]
    fn test(self, o: F4, f: impl Fn(f64, f64) -> bool) -> M4 {
        M4([
            M4::of(f(self.0[0], o.0[0])),
            M4::of(f(self.0[1], o.0[1])),
            M4::of(f(self.0[2], o.0[2])),
            M4::of(f(self.0[3], o.0[3])),
        ])
    }
    #[inline(always)]
    pub fn sqrt(self) -> F4 {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    pub fn abs(self) -> F4 {
        self.map(f64::abs)
    }
    /// `f64::min` per lane.
    #[inline(always)]
    pub fn min(self, o: F4) -> F4 {
        self.zip(o, f64::min)
    }
    /// `f64::max` per lane.
    #[inline(always)]
    pub fn max(self, o: F4) -> F4 {
        self.zip(o, f64::max)
    }
    /// `f64::clamp(self, -h, h)` per lane (the same two comparisons in the
    /// same order; `h ≥ 0` in every lane).
    #[inline(always)]
    pub fn clamp_sym(self, h: F4) -> F4 {
        let lo = -h;
        let x = F4::select(self.lt(lo), lo, self);
        F4::select(x.gt(h), h, x)
    }
    #[inline(always)]
    pub fn lt(self, o: F4) -> M4 {
        self.test(o, |a, b| a < b)
    }
    #[inline(always)]
    pub fn gt(self, o: F4) -> M4 {
        self.test(o, |a, b| a > b)
    }
    #[inline(always)]
    pub fn ge(self, o: F4) -> M4 {
        self.test(o, |a, b| a >= b)
    }
    #[inline(always)]
    pub fn eq(self, o: F4) -> M4 {
        self.test(o, |a, b| a == b)
    }
    /// `m ? a : b` per lane.
    #[inline(always)]
    pub fn select(m: M4, a: F4, b: F4) -> F4 {
        let blend =
            |k: usize| f64::from_bits((a.0[k].to_bits() & m.0[k]) | (b.0[k].to_bits() & !m.0[k]));
        F4([blend(0), blend(1), blend(2), blend(3)])
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                self.zip(o, |a, b| a $op b)
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl Neg for F4 {
    type Output = F4;
    #[inline(always)]
    fn neg(self) -> F4 {
        self.map(|a| -a)
    }
}

impl M4 {
    /// The lane mask of a condition.
    #[inline(always)]
    pub fn of(c: bool) -> u64 {
        if c { u64::MAX } else { 0 }
    }
    /// Lane `k`'s condition.
    #[inline(always)]
    pub fn at(self, k: usize) -> bool {
        self.0[k] != 0
    }
    /// `m ? a : b` per lane.
    #[inline(always)]
    pub fn select(m: M4, a: M4, b: M4) -> M4 {
        M4(std::array::from_fn(|k| {
            (a.0[k] & m.0[k]) | (b.0[k] & !m.0[k])
        }))
    }
}

impl BitAnd for M4 {
    type Output = M4;
    #[inline(always)]
    fn bitand(self, o: M4) -> M4 {
        M4(std::array::from_fn(|k| self.0[k] & o.0[k]))
    }
}

impl BitOr for M4 {
    type Output = M4;
    #[inline(always)]
    fn bitor(self, o: M4) -> M4 {
        M4(std::array::from_fn(|k| self.0[k] | o.0[k]))
    }
}

impl Not for M4 {
    type Output = M4;
    #[inline(always)]
    fn not(self) -> M4 {
        M4(std::array::from_fn(|k| !self.0[k]))
    }
}

/// A switch that makes a lanes kernel give way to its scalar kernel (the
/// same bits either way), to compare the two in tests and benchmarks.
pub struct ScalarSwitch(AtomicBool);

impl ScalarSwitch {
    pub const fn new() -> Self {
        ScalarSwitch(AtomicBool::new(false))
    }
    /// The scalar kernel (`true`) or the lanes again (`false`).
    pub fn force_scalar(&self, on: bool) {
        self.0.store(on, Ordering::Relaxed);
    }
    /// Whether the lanes run.
    #[inline(always)]
    pub fn lanes_on(&self) -> bool {
        !self.0.load(Ordering::Relaxed)
    }
}

impl Default for ScalarSwitch {
    fn default() -> Self {
        Self::new()
    }
}

/// `+`, `−` and unary `−` of a lane vector type, component by component.
macro_rules! lane_vector_ops {
    ($t:ident { $($c:ident),+ }) => {
        impl Add for $t {
            type Output = $t;
            #[inline(always)]
            fn add(self, o: $t) -> $t {
                $t { $($c: self.$c + o.$c),+ }
            }
        }
        impl Sub for $t {
            type Output = $t;
            #[inline(always)]
            fn sub(self, o: $t) -> $t {
                $t { $($c: self.$c - o.$c),+ }
            }
        }
        impl Neg for $t {
            type Output = $t;
            #[inline(always)]
            fn neg(self) -> $t {
                $t { $($c: -self.$c),+ }
            }
        }
    };
}

/// Four 2D vectors, one per lane: the operations of `nalgebra::Vector2`
/// component by component (`dot` is `x·x′ + y·y′`, as
/// [`crate::math::Vector::dot`]).
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct V4 {
    pub x: F4,
    pub y: F4,
}

impl V4 {
    #[inline(always)]
    pub fn dot(self, o: V4) -> F4 {
        self.x * o.x + self.y * o.y
    }
    #[inline(always)]
    pub fn norm2(self) -> F4 {
        self.dot(self)
    }
    /// `self * s` (each component times its lane's scalar).
    #[inline(always)]
    pub fn scale(self, s: F4) -> V4 {
        V4 {
            x: self.x * s,
            y: self.y * s,
        }
    }
    /// The 2D cross product `self × o` (a scalar per lane).
    #[inline(always)]
    pub fn cross(self, o: V4) -> F4 {
        self.x * o.y - self.y * o.x
    }
    /// `ω × self` for an angular velocity ω about z: (−ω y, ω x).
    #[inline(always)]
    pub fn turned_by(self, w: F4) -> V4 {
        V4 {
            x: -w * self.y,
            y: w * self.x,
        }
    }
    #[inline(always)]
    pub fn select(m: M4, a: V4, b: V4) -> V4 {
        V4 {
            x: F4::select(m, a.x, b.x),
            y: F4::select(m, a.y, b.y),
        }
    }
}

lane_vector_ops!(V4 { x, y });

/// What the contact law needs of four vectors, one per lane, in 2D
/// ([`V4`]) or 3D ([`V4x3`]): each operation that of [`crate::math::Vector`]
/// on every lane, components in the same order.
pub trait LaneVector:
    Copy + Default + Add<Output = Self> + Sub<Output = Self> + Neg<Output = Self>
{
    /// The dot product, summed in component order.
    fn dot(self, o: Self) -> F4;
    #[inline(always)]
    fn norm2(self) -> F4 {
        self.dot(self)
    }
    /// `self * s` (each component times its lane's scalar).
    fn scale(self, s: F4) -> Self;
    /// `m ? a : b` per lane.
    fn select(m: M4, a: Self, b: Self) -> Self;
}

impl LaneVector for V4 {
    #[inline(always)]
    fn dot(self, o: V4) -> F4 {
        V4::dot(self, o)
    }
    #[inline(always)]
    fn scale(self, s: F4) -> V4 {
        V4::scale(self, s)
    }
    #[inline(always)]
    fn select(m: M4, a: V4, b: V4) -> V4 {
        V4::select(m, a, b)
    }
}

/// Four 3D vectors, one per lane: the operations of `nalgebra::Vector3`
/// component by component, as [`crate::math::Dim3`] writes them.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct V4x3 {
    pub x: F4,
    pub y: F4,
    pub z: F4,
}

impl V4x3 {
    /// `self × o` (`Dim3::cross_av` and `Dim3::cross_vv`: the same formula).
    #[inline(always)]
    pub fn cross(self, o: V4x3) -> V4x3 {
        V4x3 {
            x: self.y * o.z - self.z * o.y,
            y: self.z * o.x - self.x * o.z,
            z: self.x * o.y - self.y * o.x,
        }
    }
}

impl LaneVector for V4x3 {
    #[inline(always)]
    fn dot(self, o: V4x3) -> F4 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    #[inline(always)]
    fn scale(self, s: F4) -> V4x3 {
        V4x3 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
    #[inline(always)]
    fn select(m: M4, a: V4x3, b: V4x3) -> V4x3 {
        V4x3 {
            x: F4::select(m, a.x, b.x),
            y: F4::select(m, a.y, b.y),
            z: F4::select(m, a.z, b.z),
        }
    }
}

lane_vector_ops!(V4x3 { x, y, z });

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_give_the_scalar_bits() {
        let a = F4([1.0 / 3.0, -2.5e-7, 7.0, f64::MIN_POSITIVE]);
        let b = F4([3.0, 1.0e-9, -0.0, 0.1]);
        for k in 0..4 {
            let (x, y) = (a.0[k], b.0[k]);
            assert_eq!((a + b).0[k].to_bits(), (x + y).to_bits());
            assert_eq!((a - b).0[k].to_bits(), (x - y).to_bits());
            assert_eq!((a * b).0[k].to_bits(), (x * y).to_bits());
            assert_eq!((a / b).0[k].to_bits(), (x / y).to_bits());
            assert_eq!(a.abs().sqrt().0[k].to_bits(), x.abs().sqrt().to_bits());
            assert_eq!(a.min(b).0[k].to_bits(), x.min(y).to_bits());
            assert_eq!(a.max(b).0[k].to_bits(), x.max(y).to_bits());
            let h = y.abs();
            assert_eq!(
                a.clamp_sym(b.abs()).0[k].to_bits(),
                x.clamp(-h, h).to_bits()
            );
        }
        // select keeps one side per lane, a NaN on the other side included
        let m = a.gt(b);
        assert_eq!(m, M4([0, 0, u64::MAX, 0]));
        let s = F4::select(m, a, a / F4::splat(0.0) * F4::splat(0.0));
        assert_eq!(s.0[2], 7.0);
        assert!(s.0[0].is_nan());
    }
}
