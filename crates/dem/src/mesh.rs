//! Triangle-mesh walls (LIGGGHTS `fix mesh/surface` + `fix move/mesh`).
//!
//! A [`TriangleMesh`] is body-frame geometry: vertices, triangles, the
//! triangles incident to each edge and vertex, and a bounding volume
//! hierarchy of the triangles. A [`MeshWall`] places it in the world with a
//! rigid pose (rotation + translation) that its [`SurfaceMotion`] advances
//! every step; particle centres are taken into the body frame, so the
//! geometry is never rewritten.
//!
//! **Contacts.** A sphere may touch several features of a mesh at once; each
//! contact is keyed by its *feature* — a face (triangle), an edge or a vertex
//! ([`Feature`]) — and the world keeps each apart with its own tangential
//! history. The closest point of the sphere's centre on each nearby triangle
//! is found with its region (face, edge, vertex; Ericson, *Real-Time
//! Collision Detection*, §5.1.5). The rule that makes a sphere touching two
//! triangles across a shared edge or vertex get one contact, not two
//! (decision, written here because LIGGGHTS users meet its failure as force
//! jumps):
//! - a face contact always counts;
//! - an edge or vertex contact counts only when *every* triangle incident to
//!   that edge or vertex has its closest point there too (within
//!   [`COINCIDE`] × r): the sphere is then in the edge's or vertex's own
//!   normal cone. When some incident triangle has a closer point elsewhere,
//!   the sphere is above that triangle's face, and that face (or another
//!   feature) carries the contact instead;
//! - valid contacts whose closest points coincide are one contact (ties in
//!   the region classification on a shared edge), keyed by the lowest
//!   feature key (vertex before edge before face).
//!
//! So a sphere resting on a triangulated plane feels exactly the analytic
//! plane's force anywhere — on a face, across an edge, over a vertex — and a
//! sphere in a concave pocket touches each face of the pocket once.
//!
//! **History.** When a contact moves from one feature to an adjacent one
//! (they share a mesh vertex: face → edge → face of the next triangle) its
//! tangential spring goes with it ([`crate::Wall::adjacent`]).
//!
//! **Motion.** The world refreshes candidate lists when the mesh has moved
//! more than skin/2 since the last refresh ([`crate::Wall::moved_since_mark`]),
//! so that the particle's skin/2 and the mesh's skin/2 never add to more than
//! the skin.

use crate::checkpoint::{CheckpointError, Decoder, Encoder};
use crate::math::Dim3;
use crate::wall::{FeatureProbe, SurfaceMotion, Wall, WallProbe};
use nalgebra::{Matrix3, Vector3};
use std::sync::Arc;

type V3 = Vector3<f64>;

/// Closest points of two reports closer than this fraction of the radius are
/// the same point (rounding in the region tests is ~10⁻¹⁶ of the coordinates).
pub const COINCIDE: f64 = 1e-9;

/// What is wrong with a mesh.
#[derive(Debug, thiserror::Error)]
#[error("{}", .problems.join("; "))]
pub struct MeshError {
    /// Every problem found, one sentence each.
    pub problems: Vec<String>,
}

/// A feature of a mesh: where a contact's closest point lies.
#[derive(Copy, Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Feature {
    Vertex(u32),
    /// The two vertex indices, smaller first.
    Edge(u32, u32),
    Face(u32),
}

impl Feature {
    /// The key a contact carries: kind in bits 62–63 (vertex 0, edge 1,
    /// face 2), so that keys order vertex < edge < face.
    pub fn key(self) -> u64 {
        match self {
            Feature::Vertex(a) => a as u64,
            Feature::Edge(a, b) => (1 << 62) | ((a as u64) << 31) | b as u64,
            Feature::Face(t) => (2 << 62) | t as u64,
        }
    }
    pub fn from_key(k: u64) -> Feature {
        let m = (1u64 << 31) - 1;
        match k >> 62 {
            0 => Feature::Vertex((k & m) as u32),
            1 => Feature::Edge(((k >> 31) & m) as u32, (k & m) as u32),
            _ => Feature::Face((k & m) as u32),
        }
    }
}

#[derive(Clone, Debug)]
struct Node {
    lo: V3,
    hi: V3,
    /// Leaf: `first..first + count` in `order`; inner: children `first`, `first + 1`.
    first: u32,
    count: u32,
}

/// Body-frame triangle mesh with its topology and a bounding volume hierarchy.
#[derive(Clone, Debug)]
pub struct TriangleMesh {
    vertices: Vec<V3>,
    triangles: Vec<[u32; 3]>,
    /// The corners of each triangle (copied, for the closest-point test).
    corners: Vec<[V3; 3]>,
    /// Sorted (edge, incident triangles).
    edges: Vec<((u32, u32), Vec<u32>)>,
    vertex_tris: Vec<Vec<u32>>,
    nodes: Vec<Node>,
    order: Vec<u32>,
}

const LEAF: usize = 4;

impl TriangleMesh {
    /// A mesh from vertices and triangles (indices into `vertices`). Every
    /// problem is reported at once: no triangles, an index out of range, a
    /// coordinate that is not finite, a degenerate triangle (repeated vertex
    /// or zero area).
    pub fn new(vertices: Vec<[f64; 3]>, triangles: Vec<[u32; 3]>) -> Result<Self, MeshError> {
        let mut problems = vec![];
        if triangles.is_empty() {
            problems.push("the mesh has no triangles".to_string());
        }
        if vertices.len() >= (1 << 31) || triangles.len() >= (1 << 31) {
            problems.push("the mesh has 2³¹ or more vertices or triangles".to_string());
        }
        for (k, v) in vertices.iter().enumerate() {
            if v.iter().any(|c| !c.is_finite()) {
                problems.push(format!("vertex {k} has a coordinate that is not finite"));
            }
        }
        let vs: Vec<V3> = vertices.iter().map(|v| V3::new(v[0], v[1], v[2])).collect();
        for (t, tri) in triangles.iter().enumerate() {
            if let Some(&i) = tri.iter().find(|&&i| i as usize >= vs.len()) {
                problems.push(format!(
                    "triangle {t} refers to vertex {i}, but there are {}",
                    vs.len()
                ));
                continue;
            }
            let [a, b, c] = tri.map(|i| vs[i as usize]);
            let longest = (b - a).norm().max((c - b).norm()).max((a - c).norm());
            let area2 = (b - a).cross(&(c - a)).norm();
            if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
                problems.push(format!("triangle {t} repeats a vertex"));
            } else if !(area2 > 1e-12 * longest * longest) {
                problems.push(format!(
                    "triangle {t} is degenerate (its vertices are collinear or coincide)"
                ));
            }
        }
        if !problems.is_empty() {
            return Err(MeshError { problems });
        }
        let mut edge_list: Vec<((u32, u32), u32)> = Vec::with_capacity(3 * triangles.len());
        let mut vertex_tris = vec![vec![]; vs.len()];
        for (t, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                edge_list.push(((a.min(b), a.max(b)), t as u32));
                vertex_tris[tri[k] as usize].push(t as u32);
            }
        }
        edge_list.sort_unstable();
        let mut edges: Vec<((u32, u32), Vec<u32>)> = vec![];
        for (e, t) in edge_list {
            match edges.last_mut() {
                Some((le, ts)) if *le == e => ts.push(t),
                _ => edges.push((e, vec![t])),
            }
        }
        let corners = triangles
            .iter()
            .map(|t| t.map(|i| vs[i as usize]))
            .collect();
        let mut m = TriangleMesh {
            vertices: vs,
            triangles,
            corners,
            edges,
            vertex_tris,
            nodes: vec![],
            order: vec![],
        };
        m.build_tree();
        Ok(m)
    }

    pub fn vertices(&self) -> impl Iterator<Item = [f64; 3]> + '_ {
        self.vertices.iter().map(|v| [v.x, v.y, v.z])
    }
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }
    #[inline]
    fn corners(&self, t: u32) -> [V3; 3] {
        self.corners[t as usize]
    }

    fn tri_bounds(&self, ts: &[u32]) -> (V3, V3) {
        let (mut lo, mut hi) = (V3::repeat(f64::INFINITY), V3::repeat(f64::NEG_INFINITY));
        for &t in ts {
            for c in self.corners(t) {
                lo = lo.inf(&c);
                hi = hi.sup(&c);
            }
        }
        (lo, hi)
    }

    /// Median split along the longest axis of the centroids' box, ties by
    /// index: the same tree for the same mesh on every machine.
    fn build_tree(&mut self) {
        let mut order: Vec<u32> = (0..self.triangles.len() as u32).collect();
        let centroid: Vec<V3> = (0..self.triangles.len() as u32)
            .map(|t| {
                let [a, b, c] = self.corners(t);
                (a + b + c) / 3.0
            })
            .collect();
        let mut nodes = vec![];
        // (node index, range in `order`)
        let mut stack = vec![(0usize, 0usize, order.len())];
        nodes.push(Node {
            lo: V3::zeros(),
            hi: V3::zeros(),
            first: 0,
            count: 0,
        });
        while let Some((ni, a, b)) = stack.pop() {
            let (lo, hi) = self.tri_bounds(&order[a..b]);
            nodes[ni].lo = lo;
            nodes[ni].hi = hi;
            if b - a <= LEAF {
                nodes[ni].first = a as u32;
                nodes[ni].count = (b - a) as u32;
                continue;
            }
            let (mut clo, mut chi) = (V3::repeat(f64::INFINITY), V3::repeat(f64::NEG_INFINITY));
            for &t in &order[a..b] {
                clo = clo.inf(&centroid[t as usize]);
                chi = chi.sup(&centroid[t as usize]);
            }
            let ext = chi - clo;
            let axis = if ext.x >= ext.y && ext.x >= ext.z {
                0
            } else if ext.y >= ext.z {
                1
            } else {
                2
            };
            order[a..b].sort_by(|&p, &q| {
                centroid[p as usize][axis]
                    .total_cmp(&centroid[q as usize][axis])
                    .then(p.cmp(&q))
            });
            let mid = (a + b) / 2;
            let left = nodes.len();
            for _ in 0..2 {
                nodes.push(Node {
                    lo: V3::zeros(),
                    hi: V3::zeros(),
                    first: 0,
                    count: 0,
                });
            }
            nodes[ni].first = left as u32;
            stack.push((left, a, mid));
            stack.push((left + 1, mid, b));
        }
        self.nodes = nodes;
        self.order = order;
    }

    /// Triangles whose bounding box comes within `reach` of body-frame point
    /// `p`, pushed in increasing index order.
    pub fn near(&self, p: V3, reach: f64, out: &mut Vec<u32>) {
        let start = out.len();
        // the tree is balanced (median splits): depth ≤ log₂(n/LEAF) + 1 < 64
        let mut stack = [0u32; 64];
        let mut top = 1;
        let r2 = reach * reach;
        while top > 0 {
            top -= 1;
            let n = &self.nodes[stack[top] as usize];
            let d = (n.lo - p).sup(&(p - n.hi)).sup(&V3::zeros());
            if d.norm_squared() > r2 {
                continue;
            }
            if n.count > 0 {
                out.extend_from_slice(&self.order[n.first as usize..(n.first + n.count) as usize]);
            } else {
                stack[top] = n.first;
                stack[top + 1] = n.first + 1;
                top += 2;
            }
        }
        out[start..].sort_unstable();
    }

    /// Closest point of triangle `t` to `p`, and the feature it lies on.
    pub fn closest(&self, t: u32, p: V3) -> (V3, Feature) {
        let tri = self.triangles[t as usize];
        let [a, b, c] = self.corners(t);
        let e = |i: usize, j: usize| {
            let (u, v) = (tri[i], tri[j]);
            Feature::Edge(u.min(v), u.max(v))
        };
        let (ab, ac, ap) = (b - a, c - a, p - a);
        let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
        if d1 <= 0.0 && d2 <= 0.0 {
            return (a, Feature::Vertex(tri[0]));
        }
        let bp = p - b;
        let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
        if d3 >= 0.0 && d4 <= d3 {
            return (b, Feature::Vertex(tri[1]));
        }
        let vc = d1 * d4 - d3 * d2;
        if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
            let v = d1 / (d1 - d3);
            return (a + ab * v, e(0, 1));
        }
        let cp = p - c;
        let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
        if d6 >= 0.0 && d5 <= d6 {
            return (c, Feature::Vertex(tri[2]));
        }
        let vb = d5 * d2 - d1 * d6;
        if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
            let w = d2 / (d2 - d6);
            return (a + ac * w, e(0, 2));
        }
        let va = d3 * d6 - d5 * d4;
        if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
            let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
            return (b + (c - b) * w, e(1, 2));
        }
        let denom = 1.0 / (va + vb + vc);
        let (v, w) = (vb * denom, vc * denom);
        (a + ab * v + ac * w, Feature::Face(t))
    }

    /// Unit normal of triangle `t` (right-handed in its vertex order).
    pub fn normal(&self, t: u32) -> V3 {
        let [a, b, c] = self.corners(t);
        (b - a).cross(&(c - a)).normalize()
    }

    /// The triangles incident to an edge or a vertex (a face: itself).
    pub fn incident(&self, f: Feature) -> &[u32] {
        match f {
            Feature::Vertex(v) => &self.vertex_tris[v as usize],
            Feature::Edge(a, b) => {
                let k = self
                    .edges
                    .binary_search_by(|(e, _)| e.cmp(&(a, b)))
                    .expect("an edge of the mesh");
                &self.edges[k].1
            }
            Feature::Face(_) => &[],
        }
    }

    fn feature_vertices(&self, f: Feature) -> ([u32; 3], usize) {
        match f {
            Feature::Vertex(v) => ([v, v, v], 1),
            Feature::Edge(a, b) => ([a, b, b], 2),
            Feature::Face(t) => (self.triangles[t as usize], 3),
        }
    }

    /// Whether two features share a vertex (or are the same).
    pub fn adjacent(&self, a: Feature, b: Feature) -> bool {
        let (va, na) = self.feature_vertices(a);
        let (vb, nb) = self.feature_vertices(b);
        va[..na].iter().any(|x| vb[..nb].contains(x))
    }

    /// Contacts of a sphere (body-frame centre `p`, radius `r`) with the
    /// candidate triangles `cand`, after the shared-edge/vertex rule of the
    /// module docs: (feature, closest point, distance), ordered by feature key.
    ///
    /// `cand` must hold every triangle now within `r` of `p` (the world's
    /// candidate lists do: they hold those within r + skin at the last
    /// refresh, and particle and mesh have moved less than skin since). Then
    /// a triangle incident to an edge or vertex that is not within `r` has
    /// its closest point elsewhere, and the rule needs no triangle beyond
    /// the candidates.
    pub fn contacts(&self, p: V3, r: f64, cand: &[u32], out: &mut Vec<(Feature, V3, f64)>) {
        thread_local! {
            static NEAR: std::cell::RefCell<Vec<(u32, V3, Feature, f64)>> =
                const { std::cell::RefCell::new(Vec::new()) };
        }
        NEAR.with(|near| {
            let mut near = near.borrow_mut();
            near.clear();
            for &t in cand {
                let (q, f) = self.closest(t, p);
                let d2 = (p - q).norm_squared();
                if d2 < r * r {
                    near.push((t, q, f, d2));
                }
            }
            let start = out.len();
            let tol = COINCIDE * r;
            for &(t, q, f, d2) in near.iter() {
                let valid = match f {
                    Feature::Face(_) => true,
                    _ => self.incident(f).iter().all(|&u| {
                        u == t
                            || near
                                .iter()
                                .any(|&(u2, q2, _, _)| u2 == u && (q2 - q).norm() <= tol)
                    }),
                };
                if !valid {
                    continue;
                }
                match out[start..]
                    .iter_mut()
                    .find(|(_, q2, _)| (q2 - q).norm() <= tol)
                {
                    Some(c) => {
                        if f.key() < c.0.key() {
                            c.0 = f;
                        }
                    }
                    None => out.push((f, q, d2.sqrt())),
                }
            }
            out[start..].sort_by_key(|c| c.0.key());
        })
    }
}

/// A single-flight helicoid screw flight with thickness, as a closed
/// triangle mesh (MercuryDPM's `Screw` as a mesh; the stirrer's screw, spec
/// §3 B.1). The axis is +y through the origin; the flight's mid-surface is
/// y = `y0` + `pitch` φ / 2π for φ ∈ [0, 2π `turns`], at the points
/// (ρ cos φ, y, −h ρ sin φ) for ρ ∈ [`r_inner`, `r_outer`], with h = +1
/// (right-handed: y rises as φ turns counter-clockwise seen from +y) or −1.
/// The flight is `thickness` thick along y. `segments_per_turn` × `radial`
/// quads per surface; top, bottom, inner and outer rims and both ends close
/// it, with outward normals (right-handed vertex order).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Helicoid {
    pub r_inner: f64,
    pub r_outer: f64,
    pub pitch: f64,
    pub thickness: f64,
    pub y0: f64,
    pub turns: f64,
    pub right_handed: bool,
    pub segments_per_turn: usize,
    pub radial: usize,
}

impl Helicoid {
    /// Every problem with the parameters, one sentence each.
    pub fn problems(&self) -> Vec<String> {
        let mut p = vec![];
        if !(self.r_inner >= 0.0 && self.r_outer > self.r_inner) {
            p.push(format!(
                "the flight's radii must satisfy 0 ≤ inner < outer (inner {}, outer {})",
                self.r_inner, self.r_outer
            ));
        }
        if !(self.pitch > 0.0) {
            p.push(format!("the pitch must be positive ({})", self.pitch));
        }
        if !(self.thickness > 0.0 && self.thickness < self.pitch) {
            p.push(format!(
                "the thickness must be positive and below the pitch ({} vs pitch {})",
                self.thickness, self.pitch
            ));
        }
        if !(self.turns > 0.0) || !self.y0.is_finite() {
            p.push(format!(
                "the flight needs turns > 0 and a finite start (turns {}, y0 {})",
                self.turns, self.y0
            ));
        }
        if self.segments_per_turn < 8 || self.radial < 1 {
            p.push(format!(
                "at least 8 segments per turn and 1 radial segment ({} and {})",
                self.segments_per_turn, self.radial
            ));
        }
        p
    }

    /// The height of the flight's mid-surface at angle φ (0 at the start).
    pub fn mid_height(&self, phi: f64) -> f64 {
        self.y0 + self.pitch * phi / std::f64::consts::TAU
    }

    /// The closed mesh.
    pub fn mesh(&self) -> Result<TriangleMesh, MeshError> {
        let problems = self.problems();
        if !problems.is_empty() {
            return Err(MeshError { problems });
        }
        let nphi = ((self.turns * self.segments_per_turn as f64).ceil() as usize).max(1);
        let nr = self.radial;
        let hand = if self.right_handed { 1.0 } else { -1.0 };
        let phi_max = std::f64::consts::TAU * self.turns;
        let mut v: Vec<[f64; 3]> = Vec::with_capacity(2 * (nr + 1) * (nphi + 1));
        // layer 0 bottom, 1 top; index (layer, i radial, k angular)
        let id =
            |layer: usize, i: usize, k: usize| ((layer * (nphi + 1) + k) * (nr + 1) + i) as u32;
        for layer in 0..2 {
            let dy = (layer as f64 - 0.5) * self.thickness;
            for k in 0..=nphi {
                let phi = phi_max * k as f64 / nphi as f64;
                let y = self.mid_height(phi) + dy;
                for i in 0..=nr {
                    let rho = self.r_inner + (self.r_outer - self.r_inner) * i as f64 / nr as f64;
                    v.push([rho * phi.cos(), y, -hand * rho * phi.sin()]);
                }
            }
        }
        let mut t: Vec<[u32; 3]> = vec![];
        // a quad a-b-c-d (counter-clockwise seen from outside) as two triangles
        let mut quad = |a: u32, b: u32, c: u32, d: u32, flip: bool| {
            if flip {
                t.push([a, c, b]);
                t.push([a, d, c]);
            } else {
                t.push([a, b, c]);
                t.push([a, c, d]);
            }
        };
        // for a right-handed flight, (radial, angular) is the orientation of
        // the top surface seen from above; a left-handed one mirrors z
        let lh = !self.right_handed;
        for k in 0..nphi {
            for i in 0..nr {
                quad(
                    id(1, i, k),
                    id(1, i + 1, k),
                    id(1, i + 1, k + 1),
                    id(1, i, k + 1),
                    lh,
                );
                quad(
                    id(0, i, k),
                    id(0, i, k + 1),
                    id(0, i + 1, k + 1),
                    id(0, i + 1, k),
                    lh,
                );
            }
            // outer and inner rims
            quad(
                id(0, nr, k),
                id(0, nr, k + 1),
                id(1, nr, k + 1),
                id(1, nr, k),
                lh,
            );
            quad(
                id(0, 0, k),
                id(1, 0, k),
                id(1, 0, k + 1),
                id(0, 0, k + 1),
                lh,
            );
        }
        // the two ends
        for i in 0..nr {
            quad(
                id(0, i, 0),
                id(0, i + 1, 0),
                id(1, i + 1, 0),
                id(1, i, 0),
                lh,
            );
            quad(
                id(0, i, nphi),
                id(1, i, nphi),
                id(1, i + 1, nphi),
                id(0, i + 1, nphi),
                lh,
            );
        }
        TriangleMesh::new(v, t)
    }
}

/// The outer surface of a circular cylinder about +y through the origin
/// (a shaft), `segments` around, from y0 to y1, with flat ends, outward
/// normals.
pub fn shaft(radius: f64, y0: f64, y1: f64, segments: usize) -> Result<TriangleMesh, MeshError> {
    let mut problems = vec![];
    if !(radius > 0.0) || !(y1 > y0) || segments < 8 {
        problems.push(format!(
            "a shaft needs radius > 0, y1 > y0 and at least 8 segments ({radius}, {y0}..{y1}, {segments})"
        ));
        return Err(MeshError { problems });
    }
    let mut v = vec![[0.0, y0, 0.0], [0.0, y1, 0.0]];
    for y in [y0, y1] {
        for k in 0..segments {
            let a = std::f64::consts::TAU * k as f64 / segments as f64;
            v.push([radius * a.cos(), y, -radius * a.sin()]);
        }
    }
    let ring = |end: usize, k: usize| (2 + end * segments + k % segments) as u32;
    let mut t = vec![];
    for k in 0..segments {
        let (a, b) = (ring(0, k), ring(0, k + 1));
        let (c, d) = (ring(1, k + 1), ring(1, k));
        t.push([a, b, c]);
        t.push([a, c, d]);
        t.push([0, b, a]);
        t.push([1, d, c]);
    }
    TriangleMesh::new(v, t)
}

/// A triangle mesh placed in the world with a rigid pose and motion.
#[derive(Clone, Debug)]
pub struct MeshWall {
    mesh: Arc<TriangleMesh>,
    /// world = rot · body + shift
    rot: Matrix3<f64>,
    shift: V3,
    motion: SurfaceMotion<Dim3>,
    /// The pose at the last candidate refresh.
    mark_rot: Matrix3<f64>,
    mark_shift: V3,
}

impl MeshWall {
    /// The mesh at rest, placed as given (body frame = world frame).
    pub fn new(mesh: Arc<TriangleMesh>) -> Self {
        MeshWall {
            mesh,
            rot: Matrix3::identity(),
            shift: V3::zeros(),
            motion: SurfaceMotion::at_rest(),
            mark_rot: Matrix3::identity(),
            mark_shift: V3::zeros(),
        }
    }
    /// Rigid motion: angular velocity `omega` (rad/s, vector) about the axis
    /// through `centre`, which moves with `velocity`.
    pub fn moving(mut self, centre: [f64; 3], omega: [f64; 3], velocity: [f64; 3]) -> Self {
        self.motion = SurfaceMotion {
            center: V3::from(centre),
            omega: V3::from(omega),
            velocity: V3::from(velocity),
        };
        self
    }
    fn to_body(&self, x: V3) -> V3 {
        self.rot.tr_mul(&(x - self.shift))
    }
    /// World position of a body-frame point at the current pose.
    pub fn to_world(&self, b: [f64; 3]) -> [f64; 3] {
        let w = self.rot * V3::from(b) + self.shift;
        [w.x, w.y, w.z]
    }
}

/// Rotation by `angle` about unit `axis` (Rodrigues).
fn rotation(axis: V3, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    let k = Matrix3::new(
        0.0, -axis.z, axis.y, axis.z, 0.0, -axis.x, -axis.y, axis.x, 0.0,
    );
    Matrix3::identity() + k * s + k * k * (1.0 - c)
}

/// Gram–Schmidt on the columns: keeps a product of many small rotations a rotation.
fn orthonormalize(m: &mut Matrix3<f64>) {
    let a = m.column(0).normalize();
    let b = (m.column(1) - a * a.dot(&m.column(1))).normalize();
    let c = a.cross(&b);
    m.set_column(0, &a);
    m.set_column(1, &b);
    m.set_column(2, &c);
}

impl Wall<Dim3> for MeshWall {
    /// The deepest contact (input checks); the world uses [`Wall::probe_features`].
    fn probe(&self, x: V3, r: f64) -> Option<WallProbe<Dim3>> {
        let mut cand = vec![];
        self.mesh.near(self.to_body(x), r, &mut cand);
        let mut out = vec![];
        self.probe_features(x, r, &cand, &mut out);
        out.into_iter()
            .max_by(|a, b| a.delta.total_cmp(&b.delta))
            .map(|p| WallProbe {
                delta: p.delta,
                normal: p.normal,
            })
    }
    fn velocity_at(&self, x: V3) -> V3 {
        self.motion.velocity_at(x)
    }
    fn advance(&mut self, _t: f64, dt: f64) {
        let m = &mut self.motion;
        let w = m.omega.norm();
        if w > 0.0 {
            let q = rotation(m.omega / w, w * dt);
            self.rot = q * self.rot;
            orthonormalize(&mut self.rot);
            self.shift = q * (self.shift - m.center) + m.center;
        }
        self.shift += m.velocity * dt;
        m.center += m.velocity * dt;
    }
    fn set_motion(&mut self, m: SurfaceMotion<Dim3>) {
        self.motion = m;
    }
    fn kind(&self) -> &'static str {
        "mesh"
    }
    fn multi_contact(&self) -> bool {
        true
    }
    /// The triangles whose closest point is within `reach`, with that distance.
    fn candidates(&self, x: V3, reach: f64, out: &mut Vec<(u32, f64)>) {
        thread_local! {
            static NEAR: std::cell::RefCell<Vec<u32>> = const { std::cell::RefCell::new(Vec::new()) };
        }
        let p = self.to_body(x);
        NEAR.with(|near| {
            let mut near = near.borrow_mut();
            near.clear();
            self.mesh.near(p, reach, &mut near);
            for &t in near.iter() {
                let d = (p - self.mesh.closest(t, p).0).norm();
                if d <= reach {
                    out.push((t, d));
                }
            }
        })
    }
    fn probe_features(&self, x: V3, r: f64, cand: &[u32], out: &mut Vec<FeatureProbe<Dim3>>) {
        thread_local! {
            static FOUND: std::cell::RefCell<Vec<(Feature, V3, f64)>> =
                const { std::cell::RefCell::new(Vec::new()) };
        }
        FOUND.with(|found| {
            let mut found = found.borrow_mut();
            found.clear();
            let p = self.to_body(x);
            self.mesh.contacts(p, r, cand, &mut found);
            for &(f, q, d) in found.iter() {
                let nb = if d > 0.0 {
                    (p - q) / d
                } else {
                    match f {
                        Feature::Face(t) => self.mesh.normal(t),
                        _ => self.mesh.normal(self.mesh.incident(f)[0]),
                    }
                };
                out.push(FeatureProbe {
                    feature: f.key(),
                    delta: r - d,
                    normal: self.rot * nb,
                });
            }
        })
    }
    fn adjacent(&self, a: u64, b: u64) -> bool {
        self.mesh
            .adjacent(Feature::from_key(a), Feature::from_key(b))
    }
    /// The largest displacement of a vertex (every point of a triangle moves
    /// by a convex combination of its corners' displacements): exact, so
    /// that no candidate refresh comes earlier than it must.
    fn moved_since_mark(&self) -> f64 {
        let dr = self.rot - self.mark_rot;
        let ds = self.shift - self.mark_shift;
        if dr == Matrix3::zeros() {
            return ds.norm();
        }
        self.mesh
            .vertices
            .iter()
            .map(|b| (dr * b + ds).norm_squared())
            .fold(0.0, f64::max)
            .sqrt()
    }
    fn mark_candidates(&mut self) {
        self.mark_rot = self.rot;
        self.mark_shift = self.shift;
    }
    fn save_state(&self, e: &mut Encoder) {
        for m in [&self.rot, &self.mark_rot] {
            for c in m.iter() {
                e.f64(*c);
            }
        }
        e.vector(self.shift);
        e.vector(self.mark_shift);
        self.motion.save(e);
    }
    fn restore_state(&mut self, d: &mut Decoder<'_>) -> Result<(), CheckpointError> {
        for k in 0..2 {
            let mut m = Matrix3::zeros();
            for c in m.iter_mut() {
                *c = d.f64("mesh pose")?;
            }
            if k == 0 {
                self.rot = m;
            } else {
                self.mark_rot = m;
            }
        }
        self.shift = d.vector("mesh pose")?;
        self.mark_shift = d.vector("mesh pose")?;
        self.motion = SurfaceMotion::restore(d)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A square [0, n·h]² in the plane z = 0, two triangles per cell.
    pub(crate) fn grid(n: u32, h: f64) -> TriangleMesh {
        let mut v = vec![];
        for j in 0..=n {
            for i in 0..=n {
                v.push([i as f64 * h, j as f64 * h, 0.0]);
            }
        }
        let id = |i: u32, j: u32| j * (n + 1) + i;
        let mut t = vec![];
        for j in 0..n {
            for i in 0..n {
                t.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                t.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        TriangleMesh::new(v, t).unwrap()
    }

    fn contacts_at(m: &TriangleMesh, p: [f64; 3], r: f64) -> Vec<(Feature, V3, f64)> {
        let p = V3::from(p);
        let mut cand = vec![];
        m.near(p, r, &mut cand);
        let mut out = vec![];
        m.contacts(p, r, &cand, &mut out);
        out
    }

    #[test]
    fn one_contact_on_a_flat_grid_anywhere() {
        let m = grid(4, 1.0);
        let r = 0.3;
        // face interior, shared diagonal edge, axis edge, vertex of valence 6,
        // near a vertex, and a sphere larger than the triangles
        for (p, rr) in [
            ([1.3, 1.7, 0.25], r),
            ([1.5, 1.5, 0.25], r),
            ([1.5, 2.0, 0.25], r),
            ([2.0, 2.0, 0.25], r),
            ([2.0 + 1e-12, 2.0 - 1e-13, 0.25], r),
            ([2.1, 1.95, 0.25], r),
            ([1.9, 2.3, 1.4], 1.5),
        ] {
            let c = contacts_at(&m, p, rr);
            assert_eq!(c.len(), 1, "at {p:?}: {c:?}");
            assert!((c[0].2 - p[2]).abs() < 1e-12, "at {p:?}: {c:?}");
        }
    }

    #[test]
    fn a_sphere_outside_a_convex_edge_touches_the_edge_once() {
        // a roof: two triangles meeting at the ridge x = 0, z = 0, sloping down
        let v = vec![
            [0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 0.0, -1.0],
            [1.0, 1.0, -1.0],
            [-1.0, 0.0, -1.0],
            [-1.0, 1.0, -1.0],
        ];
        let t = vec![[0, 2, 3], [0, 3, 1], [0, 1, 5], [0, 5, 4]];
        let m = TriangleMesh::new(v, t).unwrap();
        let c = contacts_at(&m, [0.05, 0.5, 0.2], 0.25);
        assert_eq!(c.len(), 1, "{c:?}");
        assert!(matches!(c[0].0, Feature::Edge(0, 1)), "{c:?}");
        let d = (0.05f64 * 0.05 + 0.2 * 0.2).sqrt();
        assert!((c[0].2 - d).abs() < 1e-12);
        // above one slope: its face, not the ridge
        let p = [0.5, 0.5, -0.5 + 0.2 * 2f64.sqrt()];
        let c = contacts_at(&m, p, 0.25);
        assert_eq!(c.len(), 1, "{c:?}");
        assert!(matches!(c[0].0, Feature::Face(_)), "{c:?}");
    }

    #[test]
    fn a_sphere_in_a_corner_pocket_touches_three_faces() {
        // inside of the cube corner at the origin: the three coordinate planes,
        // each as two triangles
        let v = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 1.0],
            [1.0, 0.0, 1.0],
        ];
        let t = vec![
            [0, 1, 4],
            [0, 4, 2],
            [0, 2, 5],
            [0, 5, 3],
            [0, 3, 6],
            [0, 6, 1],
        ];
        let m = TriangleMesh::new(v, t).unwrap();
        let c = contacts_at(&m, [0.2, 0.25, 0.3], 0.35);
        assert_eq!(c.len(), 3, "{c:?}");
        let mut d: Vec<f64> = c.iter().map(|c| c.2).collect();
        d.sort_by(f64::total_cmp);
        for (a, b) in d.iter().zip([0.2, 0.25, 0.3]) {
            assert!((a - b).abs() < 1e-12);
        }
    }

    #[test]
    fn bad_meshes_list_every_problem() {
        let e = TriangleMesh::new(
            vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [2.0, 0.0, 0.0],
                [f64::NAN, 0.0, 0.0],
            ],
            vec![[0, 1, 2], [0, 1, 7], [1, 1, 2]],
        )
        .unwrap_err();
        assert_eq!(e.problems.len(), 4, "{e}");
        assert!(e.to_string().contains("triangle 0 is degenerate"));
        assert!(e.to_string().contains("refers to vertex 7"));
        assert!(e.to_string().contains("repeats a vertex"));
        assert!(e.to_string().contains("not finite"));
        assert!(TriangleMesh::new(vec![], vec![]).is_err());
    }

    #[test]
    fn tree_finds_what_a_scan_finds() {
        let m = grid(12, 0.5);
        let mut rng = crate::rng::Rng::new(7);
        for _ in 0..200 {
            let p = V3::new(
                rng.uniform() * 7.0 - 0.5,
                rng.uniform() * 7.0 - 0.5,
                rng.uniform() - 0.5,
            );
            let reach = 0.05 + rng.uniform();
            let mut got = vec![];
            m.near(p, reach, &mut got);
            let want: Vec<u32> = (0..m.triangles.len() as u32)
                .filter(|&t| (m.closest(t, p).0 - p).norm() <= reach)
                .collect();
            for t in &want {
                assert!(got.contains(t), "missing {t}");
            }
            assert!(got.windows(2).all(|w| w[0] < w[1]));
        }
    }

    /// (closed and consistently oriented: every directed edge once, its
    /// reverse once; the enclosed volume by the divergence theorem)
    fn closed_volume(m: &TriangleMesh) -> f64 {
        let mut directed = std::collections::BTreeMap::new();
        let mut vol = 0.0;
        let v: Vec<V3> = m.vertices().map(V3::from).collect();
        for t in m.triangles() {
            for k in 0..3 {
                *directed.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
            }
            let [a, b, c] = t.map(|i| v[i as usize]);
            vol += a.dot(&b.cross(&c)) / 6.0;
        }
        for (&(a, b), &n) in &directed {
            assert_eq!(n, 1, "edge {a}-{b} twice in one direction");
            assert_eq!(directed.get(&(b, a)), Some(&1), "edge {a}-{b} not closed");
        }
        vol
    }

    #[test]
    fn a_helicoid_is_closed_outward_and_has_the_flight_volume() {
        for right_handed in [true, false] {
            let h = Helicoid {
                r_inner: 0.0125,
                r_outer: 0.064115,
                pitch: 0.12823,
                thickness: 0.002,
                y0: 0.005,
                turns: 4.0,
                right_handed,
                segments_per_turn: 64,
                radial: 8,
            };
            let m = h.mesh().unwrap();
            // outward normals: positive volume; the flight is an annulus
            // swept along the helix with a vertical thickness: volume
            // π (R² − r²) × thickness × turns for a round annulus
            let vol = closed_volume(&m);
            let want = std::f64::consts::PI
                * (h.r_outer.powi(2) - h.r_inner.powi(2))
                * h.thickness
                * h.turns;
            // (the annulus is a 64-gon: area factor sin θ / θ, θ = 2π/64)
            let theta = std::f64::consts::TAU / 64.0;
            let chord = theta.sin() / theta;
            assert!((vol / (want * chord) - 1.0).abs() < 1e-3, "{vol} vs {want}");
            // every vertex on a surface y = y0 + P φ/2π ± t/2, with φ
            // counter-clockwise seen from +y for a right-handed flight
            let hand = if right_handed { 1.0 } else { -1.0 };
            for p in m.vertices() {
                let rho = (p[0] * p[0] + p[2] * p[2]).sqrt();
                assert!(rho >= h.r_inner * (1.0 - 1e-12) && rho <= h.r_outer * (1.0 + 1e-12));
                let phi = (-hand * p[2]).atan2(p[0]);
                let on = [-0.5, 0.5].iter().any(|side| {
                    let turns =
                        (p[1] - h.y0 - side * h.thickness) / h.pitch - phi / std::f64::consts::TAU;
                    (turns - turns.round()).abs() < 1e-9
                });
                assert!(on, "vertex {p:?} is on neither surface");
            }
            // a sphere just above the top surface touches it once, on a face
            let q = V3::new(
                0.0,
                h.mid_height(std::f64::consts::FRAC_PI_2) + 0.003,
                -hand * 0.04,
            );
            let mut cand = vec![];
            m.near(q, 0.0025, &mut cand);
            let mut out = vec![];
            m.contacts(q, 0.0025, &cand, &mut out);
            assert_eq!(out.len(), 1, "{out:?}");
            assert!(matches!(out[0].0, Feature::Face(_)), "{out:?}");
        }
        let mut bad = Helicoid {
            r_inner: 0.07,
            r_outer: 0.06,
            pitch: 0.1,
            thickness: 0.2,
            y0: 0.0,
            turns: 1.0,
            right_handed: true,
            segments_per_turn: 4,
            radial: 1,
        };
        assert_eq!(bad.problems().len(), 3, "{:?}", bad.problems());
        bad.r_outer = 0.08;
        assert!(bad.mesh().is_err());
    }

    #[test]
    fn a_shaft_is_closed_and_outward() {
        let m = shaft(0.0125, 0.0, 0.55, 48).unwrap();
        let vol = closed_volume(&m);
        let poly = 0.5 * 48.0 * (std::f64::consts::TAU / 48.0).sin() * 0.0125f64.powi(2) * 0.55;
        assert!((vol / poly - 1.0).abs() < 1e-9, "{vol} vs {poly}");
    }

    #[test]
    fn feature_keys_round_trip_and_order() {
        for f in [Feature::Vertex(5), Feature::Edge(3, 9), Feature::Face(11)] {
            assert_eq!(Feature::from_key(f.key()), f);
        }
        assert!(Feature::Vertex(1 << 30).key() < Feature::Edge(0, 1).key());
        assert!(Feature::Edge(1 << 30, (1 << 31) - 1).key() < Feature::Face(0).key());
    }

    #[test]
    fn a_rotating_mesh_moves_rigidly_and_bounds_its_motion() {
        let mut w = MeshWall::new(Arc::new(grid(2, 1.0))).moving(
            [1.0, 1.0, 0.0],
            [0.0, 0.0, 2.0],
            [0.0, 0.0, 0.0],
        );
        let dt = 1e-3;
        for _ in 0..500 {
            w.advance(0.0, dt);
        }
        // 1 rad about z through (1, 1): vertex (2, 1, 0) goes to (1 + cos 1, 1 + sin 1)
        let p = w.to_world([2.0, 1.0, 0.0]);
        assert!((p[0] - (1.0 + 1f64.cos())).abs() < 1e-12, "{p:?}");
        assert!((p[1] - (1.0 + 1f64.sin())).abs() < 1e-12, "{p:?}");
        // largest displacement of a vertex: the corners at √2 from the axis
        let true_max = 2.0 * 2f64.sqrt() * (0.5f64).sin();
        let bound = w.moved_since_mark();
        assert!(
            bound >= true_max - 1e-12 && bound < 3.0 * true_max,
            "{bound} vs {true_max}"
        );
        w.mark_candidates();
        assert_eq!(w.moved_since_mark(), 0.0);
    }
}
