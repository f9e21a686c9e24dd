//! Packets of coherent rays (the camera rays of one 8x8 tile) traced together through a
//! binary BVH: the tree and traversal behind `Bvh::closest_hits`.
//!
//! Data flow: `build.rs` converts the PLOC tree of each build into a `PacketBvh` (`new`, and
//! `join` for a build in parts); `bvh.rs` owns it beside the CWBVH and the triangles in its
//! leaf order, and the renderer's tile loop (`render/tile.rs`) calls `Bvh::closest_hits` with
//! the camera rays of a tile. The triangle test and tie-break are those of `triangle.rs`.
//!
//! Traversal is Wald, Boulos and Shirley's ranged packet traversal ("Ray Tracing Deformable
//! Scenes Using Dynamic Bounding Volume Hierarchies", ACM TOG 26(1), 2007): a packet of up to 64
//! rays walks the tree once; at each node it looks for the *first active ray* (the first ray,
//! from the parent's first, whose slab test hits the box), and culls the node when there is
//! none, so a node costs one 8-ray slab test in the common case where the parent's first ray
//! still hits. Children are visited near-first by the sign of that ray's direction on the axis
//! that separates their centroids. Leaves (the subtrees of up to `PACKET_LEAF_MAX` triangles
//! of the PLOC tree the CWBVH is built from) test each ray that hits the leaf's box against all
//! its triangles at once, one triangle per lane (`LeafLanes`).
//!
//! A node missed by the first chunk is then tested against the packet's bounding pyramid
//! (`Frustum`, when the rays share an origin, as camera rays do) before the other chunks are
//! scanned, so a node no ray enters costs one scalar test.
//!
//! Rays are stored as structure of arrays, 8 lanes per chunk (8 rays per slab test, 8
//! triangles per triangle test); both tests are written once over `lanes::Lanes` and compiled
//! twice: with AVX2 enabled over `Avx` (one ymm register per chunk; LLVM's auto-vectorisation
//! of plain loops gives mostly 4-wide code there) and over `Portable` (array loops) for any
//! CPU, chosen at run time (`Simd::detect`), never with `target-cpu=native`. On the bunny at
//! 1080p the same tiles traced one ray at a time over the CWBVH take 4.1x the time of the AVX2
//! packets (README, criterion `render` group).
//!
//! Why one ray against a leaf's triangles rather than a chunk of rays against one triangle:
//! near the leaves packets diverge. On the 4M-triangle knot (about 14 triangles per covered
//! pixel, 59 distinct triangles hit per 8x8 tile) a chunk that reaches a leaf has 1.4 of its 8
//! lanes in the box on average, so an 8-ray triangle test would leave 82% of its lanes idle;
//! a leaf holds 6 triangles on average, so a ray's test of all of them fills 75% of its lanes.
//! The packet is kept to the leaves: where only a few of its rays enter a node, tracing those
//! rays alone is no faster.
//!
//! The result is exactly the single-ray `Bvh::closest_hit`: the same watertight test (Woop,
//! Benthin and Wald 2013) with the same operations in the same order (Rust never contracts a
//! product and a sum into an FMA, with or without AVX2), the same tie-break (`closer`), and
//! every ray/triangle pair that needs the f64 edge recompute, and every ray whose axis
//! permutation differs from the packet's first ray, traced by the scalar `intersect` itself.
//! Culling is conservative (the robust slab test of Ize 2013 against `cull_bound`), so the
//! closest hit is found whatever the order; extra triangle tests of rays that would not have
//! visited a leaf only add candidates that the tie-break orders the same way.

use glam::Vec3A;
use obvhs::{aabb::Aabb, bvh2::Bvh2, faststack::FastStack, ray::Ray};

use crate::accel::triangle::{closer, cull_bound, intersect, Hit, RayShear, ROBUST_FAR};
use crate::num::lanes::Lanes;
use crate::num::real::Wide;
use crate::num::simd::{LaneFn, Simd};

/// Rays per packet: one 8x8 tile.
pub const PACKET: usize = 64;
/// Lanes per chunk: one AVX2 register of f32.
const LANES: usize = 8;
const CHUNKS: usize = PACKET / LANES;
/// Most triangles per leaf of the packet tree: every subtree of the PLOC tree with at most this
/// many becomes one leaf. Packets amortise a node over many rays, so leaves can be larger than
/// the CWBVH's 3, and 8 fills one chunk's lanes in the leaf test. The collapse is by size
/// alone, one pass over the nodes: it traces as fast as obvhs's SAH leaf collapse, which costs
/// 590 ms on the 4M-triangle knot. 8 rather than 4 halves the tree, which lowers the peak
/// memory of the knot's render from Python by about 13%.
const PACKET_LEAF_MAX: u32 = 8;
// A leaf's triangles fill at most one chunk's lanes (`LeafLanes`).
const _: () = assert!(PACKET_LEAF_MAX as usize <= LANES);

type F8 = [f32; LANES];

/// A node of the packet tree: 32 bytes, children side by side.
#[derive(Clone, Copy, Debug, Default)]
struct Node {
    min: [f32; 3],
    /// Inner node: index of the child with the lower centroid on `axis` (the other follows it).
    /// Leaf: slot of its first triangle (its triangles are consecutive in leaf order).
    first: u32,
    max: [f32; 3],
    /// Triangles in the leaf; 0 for an inner node.
    count: u16,
    /// Inner node: the axis along which the children's centroids differ most.
    axis: u16,
}

/// A node of obvhs's binary tree as `PacketBvh::with_leaves_of` walks it: 8 bytes.
#[derive(Clone, Copy)]
struct Link {
    /// Inner node: index of its first child (the other follows it). Leaf: its first entry of
    /// `primitive_indices`.
    first: u32,
    /// Primitives in the leaf (obvhs's binary leaves hold at most 255); 0 for an inner node.
    count: u16,
    /// Inner node: the axis along which the children's centroids differ most.
    axis: u8,
    /// Inner node: the second child has the lower centroid on `axis`.
    swap: bool,
}
const _: () = assert!(std::mem::size_of::<Link>() == 8);

/// The binary BVH for packets; its leaves' triangles are consecutive slots of `Bvh`'s leaf
/// order, which is this tree's (the order of its leaves, depth first).
#[derive(Default)]
pub(crate) struct PacketBvh {
    nodes: Vec<Node>,
    /// Triangles under the tree (slots `0..len`).
    len: usize,
    /// Depth of the tree (root = 1): bounds the traversal stack.
    depth: usize,
}

impl PacketBvh {
    /// Converts obvhs's binary tree (node 0 the root, children at `first_index` and the next),
    /// and returns the leaf order: slot `i` holds primitive `order[i]` of `bvh2`. Depth-first
    /// order, so a subtree's nodes, and its triangles, are contiguous in memory.
    pub(crate) fn new(bvh2: &Bvh2) -> (PacketBvh, Vec<u32>) {
        Self::with_leaves_of(bvh2, PACKET_LEAF_MAX)
    }

    /// `new` with leaves of at most `leaf_max` primitives (the tree over instances: 1, one
    /// transform per leaf) and the leaves of `bvh2` kept whole.
    ///
    /// The walks follow a compact copy of the tree (`Link`, 8 bytes a node, copied from obvhs's
    /// 48-byte nodes in one sequential pass). A part of a large build has about 130k nodes:
    /// 6 MB of `Bvh2Node`, 1 MB of links. Walking the nodes themselves waits on one dependent
    /// cache miss per node (a quarter of the 4M knot's build, in a profile). Boxes are read
    /// only for the nodes kept, by loads that do not depend on each other.
    pub(crate) fn with_leaves_of(bvh2: &Bvh2, leaf_max: u32) -> (PacketBvh, Vec<u32>) {
        let b = &bvh2.nodes;
        if b.is_empty() {
            return (PacketBvh::default(), Vec::new());
        }
        let mut links: Vec<Link> = b
            .iter()
            .map(|n| {
                debug_assert!(n.prim_count <= u16::MAX as u32);
                Link {
                    first: n.first_index,
                    count: n.prim_count as u16,
                    axis: 0,
                    swap: false,
                }
            })
            .collect();
        // Triangles under each node (post-order, explicit stack).
        let mut under = vec![0u32; links.len()];
        let mut todo = vec![(0usize, false)];
        while let Some((i, children_done)) = todo.pop() {
            let n = links[i];
            let (l, r) = (n.first as usize, n.first as usize + 1);
            if n.count > 0 {
                under[i] = n.count as u32;
            } else if children_done {
                under[i] = under[l].saturating_add(under[r]);
            } else {
                todo.extend([(i, true), (l, false), (r, false)]);
            }
        }
        // A node stays an inner node when it is one in `bvh2` and holds more than `leaf_max`
        // primitives; any other becomes a leaf with every primitive under it.
        let stays_inner = |links: &[Link], i: usize| links[i].count == 0 && under[i] > leaf_max;
        // The inner nodes kept: the axis along which their children's centroids differ most,
        // and which child is lower on it. Only these need their children's boxes, about one
        // inner node in six of a triangle tree.
        let mut inner = Vec::new();
        let mut todo = vec![0usize];
        while let Some(i) = todo.pop() {
            if stays_inner(&links, i) {
                let n = links[i];
                inner.push(i);
                todo.extend([n.first as usize, n.first as usize + 1]);
            }
        }
        for &i in &inner {
            let f = links[i].first as usize;
            let d = b[f + 1].aabb.center() - b[f].aabb.center();
            let axis = d.abs().max_position();
            (links[i].axis, links[i].swap) = (axis as u8, d[axis] < 0.0);
        }
        drop(inner);
        // The kept nodes, depth first, and the node of `bvh2` each comes from.
        let mut nodes = vec![Node::default()];
        let mut source = vec![0u32];
        let mut order = Vec::with_capacity(bvh2.primitive_indices.len());
        let mut depth = 0;
        let mut todo = vec![(0usize, 0usize, 1usize)];
        let mut subtree = Vec::new();
        while let Some((from, to, level)) = todo.pop() {
            depth = depth.max(level);
            let n = links[from];
            if !stays_inner(&links, from) {
                // One leaf with every triangle of the subtree.
                let first = order.len() as u32;
                subtree.push(from);
                while let Some(i) = subtree.pop() {
                    let m = links[i];
                    if m.count > 0 {
                        let prims = m.first as usize..m.first as usize + m.count as usize;
                        order.extend_from_slice(&bvh2.primitive_indices[prims]);
                    } else {
                        subtree.extend([m.first as usize, m.first as usize + 1]);
                    }
                }
                nodes[to].first = first;
                nodes[to].count = (order.len() as u32 - first) as u16;
            } else {
                // The child with the lower centroid on `axis` first.
                let (l, r) = (n.first as usize, n.first as usize + 1);
                let (low, high) = if n.swap { (r, l) } else { (l, r) };
                let base = nodes.len();
                nodes.extend([Node::default(); 2]);
                source.extend([low as u32, high as u32]);
                nodes[to].first = base as u32;
                nodes[to].axis = n.axis as u16;
                todo.push((high, base + 1, level + 1));
                todo.push((low, base, level + 1));
            }
        }
        for (node, &from) in nodes.iter_mut().zip(&source) {
            let aabb = &b[from as usize].aabb;
            node.min = aabb.min.to_array();
            node.max = aabb.max.to_array();
        }
        let bvh = PacketBvh {
            nodes,
            len: order.len(),
            depth,
        };
        (bvh, order)
    }

    /// One tree over `parts` (each with the first slot of its triangles in the joined leaf
    /// order), in the given order: binary nodes over halves of the list, so parts that the
    /// caller's median splits made neighbours stay siblings. Children are ordered as `new`
    /// orders them, by the centres of their boxes. Each part is freed once copied, so the
    /// parts and the joined tree are not all held at once.
    pub(crate) fn join(parts: Vec<(PacketBvh, u32)>) -> PacketBvh {
        let mut parts: Vec<Option<(PacketBvh, u32)>> = parts
            .into_iter()
            .filter(|(p, _)| !p.nodes.is_empty())
            .map(Some)
            .collect();
        if parts.is_empty() {
            return PacketBvh::default();
        }
        let sizes = |f: fn(&PacketBvh) -> usize| -> usize {
            parts.iter().flatten().map(|(p, _)| f(p)).sum()
        };
        let mut joined = PacketBvh {
            nodes: Vec::with_capacity(sizes(|p| p.nodes.len()) + 2 * parts.len()),
            len: sizes(|p| p.len),
            depth: 0,
        };
        joined.nodes.push(Node::default());
        let boxes: Vec<(Vec3A, Vec3A)> = parts
            .iter()
            .flatten()
            .map(|(p, _)| (Vec3A::from(p.nodes[0].min), Vec3A::from(p.nodes[0].max)))
            .collect();
        joined.place(&mut parts, &boxes, 0, 0, 1);
        joined
    }

    /// Lays out the tree over `parts[first..first + boxes.len()]` (whose root boxes are
    /// `boxes`) with its root at node `to`, `level` deep.
    fn place(
        &mut self,
        parts: &mut [Option<(PacketBvh, u32)>],
        boxes: &[(Vec3A, Vec3A)],
        first: usize,
        to: usize,
        level: usize,
    ) {
        if boxes.len() == 1 {
            let Some((part, first_slot)) = parts[first].take() else {
                return;
            };
            // The part's root lands at `to`, its node k >= 1 at `base + k - 1`.
            let base = self.nodes.len();
            let relocate = |mut n: Node| {
                n.first = if n.count == 0 {
                    (base + n.first as usize - 1) as u32
                } else {
                    first_slot + n.first
                };
                n
            };
            self.nodes[to] = relocate(part.nodes[0]);
            self.nodes
                .extend(part.nodes[1..].iter().map(|&n| relocate(n)));
            self.depth = self.depth.max(level - 1 + part.depth);
            return;
        }
        let bounds = |bs: &[(Vec3A, Vec3A)]| {
            bs.iter().fold(
                (Vec3A::INFINITY, Vec3A::NEG_INFINITY),
                |(lo, hi), &(a, b)| (lo.min(a), hi.max(b)),
            )
        };
        let half = boxes.len() / 2;
        let (left, right) = boxes.split_at(half);
        let ((llo, lhi), (rlo, rhi)) = (bounds(left), bounds(right));
        let d = (rlo + rhi) - (llo + lhi);
        let axis = d.abs().max_position();
        let base = self.nodes.len();
        self.nodes.extend([Node::default(); 2]);
        self.nodes[to] = Node {
            min: llo.min(rlo).to_array(),
            first: base as u32,
            max: lhi.max(rhi).to_array(),
            count: 0,
            axis: axis as u16,
        };
        self.depth = self.depth.max(level);
        let (low, high) = if d[axis] >= 0.0 { (0, 1) } else { (1, 0) };
        self.place(parts, left, first, base + low, level + 1);
        self.place(parts, right, first + half, base + high, level + 1);
    }

    /// The root's box (`None` for an empty tree).
    pub(crate) fn bounds(&self) -> Option<Aabb> {
        let root = self.nodes.first()?;
        Some(Aabb::new(Vec3A::from(root.min), Vec3A::from(root.max)))
    }

    /// Closest hits of `rays` (any number; traced 64 at a time) into `hits`.
    pub(crate) fn closest_hits(
        &self,
        simd: Simd,
        tris: &[[Vec3A; 3]],
        ids: &[u32],
        rays: &[Ray],
        hits: &mut [Option<Hit>],
    ) {
        assert_eq!(rays.len(), hits.len(), "one hit per ray");
        let Some((simd, scene)) = self.traversed(simd, tris, ids) else {
            hits.fill(None);
            return;
        };
        for (rays, hits) in rays.chunks(PACKET).zip(hits.chunks_mut(PACKET)) {
            simd.run(TracePacket {
                scene: &scene,
                rays,
                hits,
            });
        }
    }

    /// `closest_hits` in the compiled copy `V` the caller already runs in (a packet through
    /// the tree over instances traces each instance's BLAS with it).
    #[inline(always)]
    pub(crate) fn closest_hits_in<V: Lanes>(
        &self,
        tris: &[[Vec3A; 3]],
        ids: &[u32],
        rays: &[Ray],
        hits: &mut [Option<Hit>],
    ) {
        debug_assert_eq!((tris.len(), ids.len()), (self.len, self.len));
        if self.nodes.is_empty() {
            hits.fill(None);
            return;
        }
        let scene = Traversed {
            bvh: self,
            tris,
            ids,
        };
        for (rays, hits) in rays.chunks(PACKET).zip(hits.chunks_mut(PACKET)) {
            trace::<V>(&scene, rays, hits);
        }
    }

    /// A packet of `rays` (1 to `PACKET`) about to walk the tree leaf by leaf (`Descent`), for
    /// trees whose leaves are not triangles (the tree over instances, `tlas.rs`); `None` for
    /// an empty tree.
    #[inline(always)]
    pub(crate) fn descent<'a, V: Lanes>(&'a self, rays: &'a [Ray]) -> Option<Descent<'a>> {
        (!self.nodes.is_empty()).then(|| Descent {
            bvh: self,
            packet: Packet::new::<V>(rays, false, None),
        })
    }

    /// The tree with its triangles, and the compiled copy to run (the portable one where the
    /// CPU lacks `simd`); `None` for an empty tree.
    fn traversed<'a>(
        &'a self,
        simd: Simd,
        tris: &'a [[Vec3A; 3]],
        ids: &'a [u32],
    ) -> Option<(Simd, Traversed<'a>)> {
        debug_assert_eq!((tris.len(), ids.len()), (self.len, self.len));
        if self.nodes.is_empty() {
            return None;
        }
        let simd = if simd.available() {
            simd
        } else {
            Simd::Portable
        };
        Some((
            simd,
            Traversed {
                bvh: self,
                tris,
                ids,
            },
        ))
    }

    /// For each of `rays` (any number; traced 64 at a time), whether anything lies along it in
    /// `(tmin, tmax]`: the answers of `Bvh::occluded` ray by ray (the same triangle test, and a
    /// ray stops at any hit, as there), into `occluded`. `toward` is the point every ray ends
    /// at (give it for shadow rays toward a point light: their pyramid culls nodes), if any.
    pub(crate) fn occluded(
        &self,
        simd: Simd,
        tris: &[[Vec3A; 3]],
        ids: &[u32],
        (rays, toward): (&[Ray], Option<Vec3A>),
        occluded: &mut [bool],
    ) {
        assert_eq!(rays.len(), occluded.len(), "one answer per ray");
        let Some((simd, scene)) = self.traversed(simd, tris, ids) else {
            occluded.fill(false);
            return;
        };
        for (rays, out) in rays.chunks(PACKET).zip(occluded.chunks_mut(PACKET)) {
            simd.run(OcclusionPacket {
                scene: &scene,
                rays,
                apex: toward,
                out,
            });
        }
    }
}

/// A packet walking a tree leaf by leaf, near child first by the first ray that enters a node;
/// a ray's lanes are tested only below nodes it entered, 8 rays per slab test. The caller
/// holds the stack (`obvhs::fast_stack!` with `depth()`), pushes the root (`start`), and asks
/// for leaves (`next`) in the loop of its own compiled copy, so the work it does at each leaf
/// (an instance's BLAS traced in packets) is inlined there with the lanes' code.
pub(crate) struct Descent<'a> {
    bvh: &'a PacketBvh,
    packet: Packet<'a>,
}

impl Descent<'_> {
    /// Stack entries the walk needs.
    pub(crate) fn depth(&self) -> usize {
        self.bvh.depth + 1
    }

    /// Pushes the root with every ray.
    #[inline(always)]
    pub(crate) fn start(&self, stack: &mut impl FastStack<(u32, u64)>) {
        let n = self.packet.rays.len();
        stack.push((0, if n == PACKET { u64::MAX } else { (1 << n) - 1 }));
    }

    /// The next leaf some ray enters within `[tmin, cull]`: its first slot, and the rays that
    /// enter its box (bit `i` for ray `i`).
    #[inline(always)]
    pub(crate) fn next<V: Lanes>(
        &mut self,
        stack: &mut impl FastStack<(u32, u64)>,
    ) -> Option<(u32, u64)> {
        let p = &self.packet;
        while let Some((index, lanes)) = stack.pop() {
            let node = &self.bvh.nodes[index as usize];
            let mut entered = 0u64;
            for c in 0..p.chunks {
                let wanted = (lanes >> (LANES * c)) as u32 & 0xff;
                if wanted != 0 {
                    entered |= u64::from(p.slab::<V>(c, node) & wanted) << (LANES * c);
                }
            }
            if entered == 0 {
                continue;
            }
            if node.count != 0 {
                return Some((node.first, entered));
            }
            let first = entered.trailing_zeros() as usize;
            let flip = u32::from(p.inv[node.axis as usize][first / LANES][first % LANES] < 0.0);
            stack.push((node.first + (1 - flip), entered));
            stack.push((node.first + flip, entered));
        }
        None
    }

    /// Ray `i`'s far end, its `tmax` at first: lowered to a hit's distance, it culls the boxes
    /// beyond.
    #[inline(always)]
    pub(crate) fn cull(&mut self, i: usize) -> &mut f32 {
        &mut self.packet.cull[i / LANES][i % LANES]
    }
}

/// `occlusion` as code over the lanes.
struct OcclusionPacket<'a, 's> {
    scene: &'a Traversed<'s>,
    rays: &'a [Ray],
    apex: Option<Vec3A>,
    out: &'a mut [bool],
}

impl LaneFn for OcclusionPacket<'_, '_> {
    type Output = ();
    #[inline(always)]
    fn run<V: Wide>(self) {
        let mut p = Packet::new::<V>(self.rays, true, self.apex);
        obvhs::fast_stack!((u32, u32), (48, 96), self.scene.bvh.depth + 1, stack, {
            p.traverse::<V>(self.scene, &mut stack)
        });
        for (i, o) in self.out.iter_mut().enumerate() {
            *o = p.occluded[i / LANES] >> (i % LANES) & 1 != 0;
        }
    }
}

/// What a packet traverses: the tree and the triangles it names.
struct Traversed<'a> {
    bvh: &'a PacketBvh,
    /// Triangles by leaf slot.
    tris: &'a [[Vec3A; 3]],
    /// Input index by leaf slot.
    ids: &'a [u32],
}

/// `trace` as code over the lanes.
struct TracePacket<'a, 's> {
    scene: &'a Traversed<'s>,
    rays: &'a [Ray],
    hits: &'a mut [Option<Hit>],
}

impl LaneFn for TracePacket<'_, '_> {
    type Output = ();
    #[inline(always)]
    fn run<V: Wide>(self) {
        trace::<V>(self.scene, self.rays, self.hits);
    }
}

/// One packet, start to finish; inlined into each compiled copy.
#[inline(always)]
fn trace<V: Lanes>(scene: &Traversed, rays: &[Ray], hits: &mut [Option<Hit>]) {
    let mut p = Packet::new::<V>(rays, false, None);
    obvhs::fast_stack!((u32, u32), (48, 96), scene.bvh.depth + 1, stack, {
        p.traverse::<V>(scene, &mut stack)
    });
    p.write(hits);
}

/// The rays of a packet and their best hits so far, 8 lanes per chunk. Lanes past the last ray
/// repeat ray 0 (harmless arithmetic) and are masked out of every decision.
struct Packet<'a> {
    rays: &'a [Ray],
    /// Chunks holding at least one ray.
    chunks: usize,
    /// Lanes of each chunk that hold a ray.
    valid: [u32; CHUNKS],
    /// Origin and inverse direction per axis (for slab tests).
    origin: [[F8; CHUNKS]; 3],
    inv: [[F8; CHUNKS]; 3],
    tmin: [F8; CHUNKS],
    tmax: [F8; CHUNKS],
    /// Lanes whose axis permutation is not the packet's: the scalar test traces them.
    scalar: [u32; CHUNKS],
    /// The packet's axis permutation (its first ray's) and each lane's permuted origin and shear.
    perm: [usize; 3],
    okx: [F8; CHUNKS],
    oky: [F8; CHUNKS],
    okz: [F8; CHUNKS],
    sx: [F8; CHUNKS],
    sy: [F8; CHUNKS],
    sz: [F8; CHUNKS],
    /// The pyramid around all rays, when they share an origin (camera rays).
    frustum: Option<Frustum>,
    /// Largest `cull` over the lanes, times the largest `|d[kz]|`: no ray reaches a point
    /// farther than this along the packet's dominant axis before its best hit.
    reach: f32,
    /// Best hit so far per lane (`id = u32::MAX`: none) and the distance nodes are culled at.
    t: [F8; CHUNKS],
    u: [F8; CHUNKS],
    v: [F8; CHUNKS],
    id: [[u32; LANES]; CHUNKS],
    slot: [[u32; LANES]; CHUNKS],
    cull: [F8; CHUNKS],
    /// Occlusion queries: a lane stops at its first hit (it leaves `valid` for `occluded`), and
    /// the packet when every lane has.
    any_hit: bool,
    occluded: [u32; CHUNKS],
    /// The box around every ray's segment `[tmin, tmax]` when all are bounded (shadow rays
    /// toward point and spot lights, which end at the light): a node outside it meets no ray.
    segments: Option<([f32; 3], [f32; 3])>,
}

/// The bounding pyramid of a packet whose rays share an origin: in the packet's permuted axes,
/// with `z` measured along the rays (`z = sign (P - o)[kz]`, the sign of their `d[kz]`), every
/// ray point has `x / z` in `slope_x` and `y / z` in `slope_y` (Reshetov, Soupikov and Hurley's
/// frustum culling for packets, "Multi-Level Ray Tracing Algorithm", SIGGRAPH 2005). A node is
/// culled for the whole packet when its box lies outside one side of the pyramid, behind the
/// origin, or beyond `reach`, by more than a rounding margin.
///
/// Shadow rays toward a point light converge instead: the pyramid then has its apex at the light
/// and spans the rays' origins (`Packet::converging`), and boxes are widened by `pad`, the
/// farthest any ray point strays from it (the rays start at offset origins and end a little
/// short of, or past, the light).
#[derive(Clone, Copy, Debug)]
struct Frustum {
    origin: [f32; 3],
    sign: f32,
    slope_x: [f32; 2],
    slope_y: [f32; 2],
    /// Largest `|d[kz]|` over the rays.
    dz: f32,
    /// Absolute widening of every box (0 for camera rays).
    pad: f32,
}

/// Relative margin of the frustum test: it culls only boxes outside by more than `2^-18` of the
/// magnitudes involved, far above the few roundings of the slopes and the relative box.
const FRUSTUM_MARGIN: f32 = 1.0 / 262_144.0;

/// `a < b` by more than the frustum's rounding margin.
#[inline(always)]
fn clearly_below(a: f32, b: f32) -> bool {
    a - b < -FRUSTUM_MARGIN * (a.abs() + b.abs())
}

/// Asks the CPU to bring `x`'s cache line in (a hint: nothing happens elsewhere than x86-64).
#[inline(always)]
fn prefetch<T>(x: Option<&T>) {
    #[cfg(target_arch = "x86_64")]
    if let Some(x) = x {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        // SAFETY: SSE is baseline on x86-64, and a prefetch never faults.
        unsafe { _mm_prefetch::<_MM_HINT_T0>((x as *const T).cast()) }
    }
}

/// `a < b ? a : b`, one `minps` (the rays' and boxes' values are never NaN here).
#[inline(always)]
fn min(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

/// `a > b ? a : b`, one `maxps`.
#[inline(always)]
fn max(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// Eight watertight ray/triangle tests (Woop, Benthin and Wald 2013) in lanes, in the packet's
/// permuted axes, with the operations of `triangle::intersect` in its order, so each lane computes
/// exactly what it computes.
struct Watertight<V> {
    u: V,
    v: V,
    w: V,
    /// The vertices' permuted z, relative to the origin.
    z: [V; 3],
    sz: V,
    inv: V,
    t: V,
    /// An edge function is exactly 0: `intersect` decides in f64.
    on_edge: V,
    /// No hit in `(tmin, tmax]`, or `on_edge`.
    miss: V,
}

impl<V: Lanes> Watertight<V> {
    /// The tests of vertices `p` (`[x, y, z]` each, permuted) against rays from `o` (permuted)
    /// with shears `[sx, sy, sz]`, over `(tmin, tmax]`.
    #[inline(always)]
    fn new(p: [[V; 3]; 3], o: [V; 3], [sx, sy, sz]: [V; 3], [tmin, tmax]: [V; 2]) -> Self {
        let [ox, oy, oz] = o;
        // Translate to the origin, shear and scale so the ray runs along +z.
        let (az, bz, cz) = (p[0][2].sub(oz), p[1][2].sub(oz), p[2][2].sub(oz));
        let ax = p[0][0].sub(ox).sub(sx.mul(az));
        let ay = p[0][1].sub(oy).sub(sy.mul(az));
        let bx = p[1][0].sub(ox).sub(sx.mul(bz));
        let by = p[1][1].sub(oy).sub(sy.mul(bz));
        let cx = p[2][0].sub(ox).sub(sx.mul(cz));
        let cy = p[2][1].sub(oy).sub(sy.mul(cz));
        // U = C x B, V = A x C, W = B x A.
        let u = cx.mul(by).sub(cy.mul(bx));
        let v = ax.mul(cy).sub(ay.mul(cx));
        let w = bx.mul(ay).sub(by.mul(ax));
        let zero = V::splat(0.0);
        let on_edge = u.eq(zero).or(v.eq(zero)).or(w.eq(zero));
        let negative = u.lt(zero).or(v.lt(zero)).or(w.lt(zero));
        let positive = u.gt(zero).or(v.gt(zero)).or(w.gt(zero));
        let det = u.add(v).add(w);
        let t_scaled = sz.mul(u.mul(az).add(v.mul(bz)).add(w.mul(cz)));
        // signum(det) for det != 0; a NaN det makes t NaN, which `le` rejects as in scalar.
        let sign = V::select(det.lt(zero), V::splat(-1.0), V::splat(1.0));
        let (t_abs, det_abs) = (t_scaled.mul(sign), det.mul(sign));
        let out_of_range = t_abs.le(tmin.mul(det_abs)).or(t_abs.gt(tmax.mul(det_abs)));
        let miss = on_edge
            .or(negative.and(positive))
            .or(det.eq(zero))
            .or(out_of_range);
        let inv = V::splat(1.0).div(det);
        Watertight {
            u,
            v,
            w,
            z: [az, bz, cz],
            sz,
            inv,
            t: t_scaled.mul(inv),
            on_edge,
            miss,
        }
    }

    /// Per lane `t`, `u`, `v` and the magnitude of the terms of `t` that `cull_bound` takes.
    #[inline(always)]
    fn candidates(&self) -> [F8; 4] {
        let [az, bz, cz] = self.z;
        let terms = (self.u.mul(az).abs())
            .add(self.v.mul(bz).abs())
            .add(self.w.mul(cz).abs());
        let magnitude = self.sz.mul(self.inv).abs().mul(terms);
        let mut lanes = [[0.0f32; LANES]; 4];
        self.t.store(&mut lanes[0]);
        self.v.mul(self.inv).store(&mut lanes[1]);
        self.w.mul(self.inv).store(&mut lanes[2]);
        magnitude.store(&mut lanes[3]);
        lanes
    }
}

/// A leaf's triangles transposed, one per lane (lanes past `count` repeat the first).
struct LeafLanes<V> {
    /// Coordinate `k` of vertex `v` of each triangle: `p[v][k]`, axes not permuted.
    p: [[V; 3]; 3],
    ids: [u32; LANES],
    /// Slot of the triangle in lane 0; lane `j` holds slot `first + j`.
    first: u32,
    count: usize,
}

impl<V: Lanes> LeafLanes<V> {
    /// The triangles of `leaf` (1 to 8 consecutive slots).
    #[inline(always)]
    fn new(scene: &Traversed, leaf: &Node) -> Self {
        let (first, count) = (leaf.first as usize, leaf.count as usize);
        debug_assert!((1..=LANES).contains(&count));
        let (tris, ids) = (
            &scene.tris[first..first + count],
            &scene.ids[first..first + count],
        );
        // Plain loops and indexing: `array::map` and `from_fn` closures here and in
        // `intersect_leaf` make the knot's packet trace 45% slower.
        let mut points = [[Vec3A::ZERO; LANES]; 3];
        let mut lane_ids = [0; LANES];
        for j in 0..LANES {
            let i = if j < count { j } else { 0 };
            for v in 0..3 {
                points[v][j] = tris[i][v];
            }
            lane_ids[j] = ids[i];
        }
        LeafLanes {
            p: [
                V::transpose(points[0]),
                V::transpose(points[1]),
                V::transpose(points[2]),
            ],
            ids: lane_ids,
            first: leaf.first,
            count,
        }
    }
}

impl<'a> Packet<'a> {
    /// Transposes the rays into lanes; the shears are computed 8 lanes at a time (the same
    /// divisions as `RayShear::new`).
    #[inline(always)]
    fn new<V: Lanes>(rays: &'a [Ray], any_hit: bool, apex: Option<Vec3A>) -> Packet<'a> {
        debug_assert!(!rays.is_empty() && rays.len() <= PACKET);
        let n = rays.len();
        let perm = RayShear::axes(rays[0].direction);
        let [kx, ky, kz] = perm;
        let zero = [[0.0; LANES]; CHUNKS];
        let mut p = Packet {
            rays,
            chunks: n.div_ceil(LANES),
            valid: [0; CHUNKS],
            origin: [zero; 3],
            inv: [zero; 3],
            tmin: zero,
            tmax: zero,
            scalar: [0; CHUNKS],
            perm,
            okx: zero,
            oky: zero,
            okz: zero,
            sx: zero,
            sy: zero,
            sz: zero,
            t: [[f32::INFINITY; LANES]; CHUNKS],
            u: zero,
            v: zero,
            id: [[u32::MAX; LANES]; CHUNKS],
            slot: [[u32::MAX; LANES]; CHUNKS],
            cull: zero,
            frustum: None,
            reach: f32::INFINITY,
            any_hit,
            occluded: [0; CHUNKS],
            segments: None,
        };
        // Rays transposed 8 at a time (a chunk's origins, directions and inverse directions
        // in three 8x3 transposes), and the lanes' tests made 8 at a time. Ray by ray, this
        // setup took a fifth of a camera packet's time on the bunny (2,400 of 11,000 cycles,
        // counted with the time-stamp counter); this way it takes 600 to 800.
        let (mut dx, mut dy, mut dz) = (zero, zero, zero);
        let o = rays[0].origin;
        let negative = rays[0].direction[kz] < 0.0;
        let mut one_origin = true;
        let zero_lanes = V::splat(0.0);
        for c in 0..p.chunks {
            let (mut origins, mut directions, mut inverses) = (
                [Vec3A::ZERO; LANES],
                [Vec3A::ZERO; LANES],
                [Vec3A::ZERO; LANES],
            );
            for l in 0..LANES {
                let i = c * LANES + l;
                let r = &rays[if i < n { i } else { 0 }];
                (origins[l], directions[l], inverses[l]) = (r.origin, r.direction, r.inv_direction);
                p.tmin[c][l] = r.tmin;
                p.tmax[c][l] = r.tmax;
            }
            p.cull[c] = p.tmax[c];
            let (origin, direction, inv) = (
                V::transpose(origins),
                V::transpose(directions),
                V::transpose(inverses),
            );
            // One origin: every lane's equal to ray 0's with the same sign bit (so the same
            // bits, but for NaN, which only leaves the pyramid out), and no ray starting behind
            // it.
            let mut same_origin = zero_lanes.le(V::load(&p.tmin[c])).bits();
            for k in 0..3 {
                origin[k].store(&mut p.origin[k][c]);
                inv[k].store(&mut p.inv[k][c]);
                let sign = if o[k].is_sign_negative() { 0xff } else { 0 };
                same_origin &= origin[k].eq(V::splat(o[k])).bits() & !(origin[k].bits() ^ sign);
            }
            one_origin = one_origin && same_origin == 0xff;
            p.okx[c] = p.origin[kx][c];
            p.oky[c] = p.origin[ky][c];
            p.okz[c] = p.origin[kz][c];
            direction[kx].store(&mut dx[c]);
            direction[ky].store(&mut dy[c]);
            direction[kz].store(&mut dz[c]);
            // The lanes whose `RayShear::axes` is the packet's: the same dominant axis (by
            // `axes`' comparisons, in its order) and the same sign along it.
            let a = [direction[0].abs(), direction[1].abs(), direction[2].abs()];
            let x_over_y = a[0].gt(a[1]);
            let x = x_over_y.and(a[0].gt(a[2]));
            let y = a[1].gt(a[2]).and_not(x_over_y);
            let dominant = match kz {
                0 => x,
                1 => y,
                _ => zero_lanes.eq(zero_lanes).and_not(x.or(y)),
            };
            let below = direction[kz].lt(zero_lanes);
            let same = if negative {
                dominant.and(below)
            } else {
                dominant.and_not(below)
            }
            .bits();
            let valid = if (c + 1) * LANES <= n {
                0xff
            } else {
                (1u32 << (n - c * LANES)) - 1
            };
            p.valid[c] = valid;
            p.scalar[c] = !same & valid;
            debug_assert!((0..LANES).all(|l| {
                let axes = RayShear::axes(directions[l]);
                (same >> l & 1 != 0) == (axes[0] == kx && axes[2] == kz)
            }));
        }
        for c in 0..p.chunks {
            let dz = V::load(&dz[c]);
            V::load(&dx[c]).div(dz).store(&mut p.sx[c]);
            V::load(&dy[c]).div(dz).store(&mut p.sy[c]);
            V::splat(1.0).div(dz).store(&mut p.sz[c]);
        }
        // The segments' box (8 rays at a time, in permuted axes), widened by a relative margin
        // so rounding never culls a hit.
        let bounded = rays.iter().all(|r| r.tmax.is_finite());
        if bounded {
            let (mut lo, mut hi) = ([0.0f32; 3], [0.0f32; 3]);
            let origins = [&p.okx, &p.oky, &p.okz];
            let directions = [&dx, &dy, &dz];
            for k in 0..3 {
                let mut range = [V::splat(f32::INFINITY), V::splat(f32::NEG_INFINITY)];
                for c in 0..p.chunks {
                    let (o, d) = (V::load(&origins[k][c]), V::load(&directions[k][c]));
                    let near = o.add(d.mul(V::load(&p.tmin[c])));
                    let far = o.add(d.mul(V::load(&p.tmax[c])));
                    range = [range[0].min(near.min(far)), range[1].max(near.max(far))];
                }
                [lo[perm[k]], hi[perm[k]]] = lanes_range(range);
            }
            let (lo, hi) = (Vec3A::from(lo), Vec3A::from(hi));
            let pad = (hi - lo).max(lo.abs().max(hi.abs())) * 1e-5;
            p.segments = Some(((lo - pad).to_array(), (hi + pad).to_array()));
        }
        // The pyramid: for one origin, one permutation and no ray starting behind it.
        if one_origin && p.scalar.iter().all(|&m| m == 0) {
            let sign = rays[0].direction[kz].signum();
            let mut f = Frustum {
                origin: o.to_array(),
                sign,
                slope_x: [f32::INFINITY, f32::NEG_INFINITY],
                slope_y: [f32::INFINITY, f32::NEG_INFINITY],
                dz: 0.0,
                pad: 0.0,
            };
            // Over every lane: lanes past the last ray repeat ray 0.
            let (lo, hi) = (V::splat(f32::INFINITY), V::splat(f32::NEG_INFINITY));
            let (mut slope_x, mut slope_y, mut dz_max) = ([lo, hi], [lo, hi], V::splat(0.0));
            let s = V::splat(sign);
            let chunks = p.sx.iter().zip(&p.sy).zip(&dz).take(p.chunks);
            for ((sx, sy), dz) in chunks {
                let (sx, sy) = (V::load(sx).mul(s), V::load(sy).mul(s));
                slope_x = [slope_x[0].min(sx), slope_x[1].max(sx)];
                slope_y = [slope_y[0].min(sy), slope_y[1].max(sy)];
                dz_max = dz_max.max(V::load(dz).abs());
            }
            f.slope_x = lanes_range(slope_x);
            f.slope_y = lanes_range(slope_y);
            f.dz = lanes_range([dz_max, dz_max])[1];
            p.frustum = Some(f);
        }
        if let (true, true, Some(apex)) = (any_hit, bounded, apex) {
            p.converging::<V>(apex, [&dx, &dy, &dz]);
        }
        p
    }

    /// The pyramid of occlusion rays that end at `apex` (a point light): from the apex toward
    /// the rays' origins, with its reach the farthest origin along the packet's axis and its pad
    /// the farthest a ray strays from the segment between its origin and the apex (twice its
    /// distance from the apex's line, plus how far it runs past the apex, plus rounding). None
    /// when a ray starts too near the apex for the pyramid to hold it. Computed 8 rays at a time
    /// in the packet's permuted axes (`d`: the permuted directions); every ray is bounded.
    #[inline(always)]
    fn converging<V: Lanes>(&mut self, apex: Vec3A, d: [&[F8; CHUNKS]; 3]) {
        let [kx, ky, kz] = self.perm;
        let back = -self.rays[0].direction[kz].signum();
        let mut f = Frustum {
            origin: apex.to_array(),
            sign: back,
            slope_x: [f32::INFINITY, f32::NEG_INFINITY],
            slope_y: [f32::INFINITY, f32::NEG_INFINITY],
            dz: 1.0,
            pad: 0.0,
        };
        // Plain loops over the chunks: `array::map` closures here leave the lanes' operations
        // uninlined, as calls.
        let (ax, ay, az) = (V::splat(apex[kx]), V::splat(apex[ky]), V::splat(apex[kz]));
        let (lo, hi) = (V::splat(f32::INFINITY), V::splat(f32::NEG_INFINITY));
        let (mut slope_x, mut slope_y, mut z_range, mut stray) = ([lo, hi], [lo, hi], [lo, hi], hi);
        let [d_x, d_y, d_z] = d;
        for c in 0..self.chunks {
            let (ox, oy, oz) = (
                V::load(&self.okx[c]),
                V::load(&self.oky[c]),
                V::load(&self.okz[c]),
            );
            let (vx, vy, vz) = (ox.sub(ax), oy.sub(ay), oz.sub(az));
            let z = vz.mul(V::splat(back));
            let (sx, sy) = (vx.div(z), vy.div(z));
            slope_x = [slope_x[0].min(sx), slope_x[1].max(sx)];
            slope_y = [slope_y[0].min(sy), slope_y[1].max(sy)];
            z_range = [z_range[0].min(z), z_range[1].max(z)];
            let (dx, dy, dz) = (V::load(&d_x[c]), V::load(&d_y[c]), V::load(&d_z[c]));
            let tmax = V::load(&self.tmax[c]);
            // How far the ray's end lies past the apex, along the ray.
            let (ex, ey, ez) = (
                ox.add(dx.mul(tmax)).sub(ax),
                oy.add(dy.mul(tmax)).sub(ay),
                oz.add(dz.mul(tmax)).sub(az),
            );
            let past = ex
                .mul(dx)
                .add(ey.mul(dy))
                .add(ez.mul(dz))
                .max(V::splat(0.0));
            // |v x d|: the origin's distance from the apex's line along the ray.
            let (cx, cy, cz) = (
                vy.mul(dz).sub(vz.mul(dy)),
                vz.mul(dx).sub(vx.mul(dz)),
                vx.mul(dy).sub(vy.mul(dx)),
            );
            let length = cx.mul(cx).add(cy.mul(cy)).add(cz.mul(cz)).sqrt();
            stray = stray.max(V::splat(2.0).mul(length).add(past));
        }
        f.slope_x = lanes_range(slope_x);
        f.slope_y = lanes_range(slope_y);
        let [near, reach] = lanes_range(z_range);
        let [_, stray] = lanes_range([stray, stray]);
        f.pad = stray * 1.5 + 1e-6 * (apex.abs().max_element() + reach);
        if !(near > 4.0 * f.pad && f.slope_x[0].is_finite() && f.slope_x[1].is_finite()) {
            return;
        }
        if !(f.slope_y[0].is_finite() && f.slope_y[1].is_finite()) {
            return;
        }
        self.reach = reach + f.pad;
        self.frustum = Some(f);
    }

    /// True when no ray of the packet can meet `node`'s box before its best hit (`frustum`).
    #[inline(always)]
    fn outside(&self, f: &Frustum, node: &Node) -> bool {
        let [kx, ky, kz] = self.perm;
        let lo = |k: usize| node.min[k] - f.origin[k] - f.pad;
        let hi = |k: usize| node.max[k] - f.origin[k] + f.pad;
        let (z0, z1) = if f.sign > 0.0 {
            (lo(kz), hi(kz))
        } else {
            (-hi(kz), -lo(kz))
        };
        if z1 < 0.0 || clearly_below(self.reach, z0) {
            return true;
        }
        // Each side: the box's largest (smallest) value of x - s z against the bounding slope s.
        let side = |a0: f32, a1: f32, [s0, s1]: [f32; 2]| {
            let z_low = if s0 >= 0.0 { z0 } else { z1 };
            let z_high = if s1 >= 0.0 { z1 } else { z0 };
            clearly_below(a1, s0 * z_low) || clearly_below(s1 * z_high, a0)
        };
        side(lo(kx), hi(kx), f.slope_x) || side(lo(ky), hi(ky), f.slope_y)
    }

    /// Lanes of chunk `c` whose ray enters `node`'s box within `[tmin, cull]`: the slab test,
    /// with the far distance widened by `ROBUST_FAR` so rounding never culls a touched box.
    #[inline(always)]
    fn slab<V: Lanes>(&self, c: usize, node: &Node) -> u32 {
        let mut near = V::load(&self.tmin[c]);
        let mut far = V::splat(f32::INFINITY);
        for k in 0..3 {
            let (o, inv) = (V::load(&self.origin[k][c]), V::load(&self.inv[k][c]));
            let t0 = V::splat(node.min[k]).sub(o).mul(inv);
            let t1 = V::splat(node.max[k]).sub(o).mul(inv);
            near = near.max(t0.min(t1));
            far = far.min(t0.max(t1));
        }
        let far = far.mul(V::splat(ROBUST_FAR)).min(V::load(&self.cull[c]));
        near.le(far).bits() & self.valid[c]
    }

    /// The first ray at or after `from` that enters `node`, and the hit lanes of its chunk.
    /// The frustum test runs only when the first chunk misses, before the others are scanned.
    #[inline(always)]
    fn first_active<V: Lanes>(&self, node: &Node, from: usize) -> Option<(usize, u32)> {
        if let Some((lo, hi)) = &self.segments {
            if (0..3).any(|k| node.max[k] < lo[k] || node.min[k] > hi[k]) {
                return None;
            }
        }
        let mut c = from / LANES;
        let mut mask = self.slab::<V>(c, node) & (!0u32 << (from % LANES));
        if mask == 0 && self.frustum.is_some_and(|f| self.outside(&f, node)) {
            return None;
        }
        while mask == 0 {
            c += 1;
            if c >= self.chunks {
                return None;
            }
            mask = self.slab::<V>(c, node);
        }
        Some((c * LANES + mask.trailing_zeros() as usize, mask))
    }

    /// Ranged traversal of the whole tree.
    #[inline(always)]
    fn traverse<V: Lanes>(&mut self, scene: &Traversed, stack: &mut impl FastStack<(u32, u32)>) {
        let nodes = &scene.bvh.nodes;
        stack.push((0, 0));
        while let Some((index, from)) = stack.pop() {
            let node = &nodes[index as usize];
            let Some((first, mask)) = self.first_active::<V>(node, from as usize) else {
                continue;
            };
            if node.count == 0 {
                // Near child first, by the first active ray's direction along the split axis.
                let (c, l) = (first / LANES, first % LANES);
                let flip = u32::from(self.inv[node.axis as usize][c][l] < 0.0);
                stack.push((node.first + (1 - flip), first as u32));
                stack.push((node.first + flip, first as u32));
                // Start fetching what the children lead to: a leaf's triangles, an inner node's
                // children. Deep nodes and leaves of a large mesh are rarely in cache, and the
                // traversal otherwise waits for node, then triangles, one after the other
                // (prefetching saves 8% of the knot's packet trace; the bunny, mostly in cache,
                // gains nothing).
                for child in &nodes[node.first as usize..node.first as usize + 2] {
                    if child.count != 0 {
                        let tris = &scene.tris[child.first as usize..][..child.count as usize];
                        prefetch(tris.first());
                        prefetch(tris.last());
                    } else {
                        prefetch(nodes.get(child.first as usize));
                    }
                }
                continue;
            }
            // Leaf: its triangles in lanes, then each ray in the box against all of them.
            if self.any_hit && self.valid[..self.chunks].iter().all(|&v| v == 0) {
                return;
            }
            let leaf = LeafLanes::<V>::new(scene, node);
            let c0 = first / LANES;
            for c in c0..self.chunks {
                let mut m = if c == c0 {
                    mask
                } else {
                    self.slab::<V>(c, node)
                };
                while m != 0 {
                    let l = m.trailing_zeros() as usize;
                    m &= m - 1;
                    self.intersect_leaf::<V>(c, l, &leaf, scene);
                }
            }
            if let (Some(f), false) = (&self.frustum, self.any_hit) {
                // The largest `cull`, 8 lanes at a time: the knot's packet trace is 3% faster
                // than with a scalar loop over the 64.
                let mut chunks = V::splat(0.0);
                for cull in &self.cull[..self.chunks] {
                    chunks = chunks.max(V::load(cull));
                }
                let mut lanes = [0.0f32; LANES];
                chunks.store(&mut lanes);
                let mut far = 0.0f32;
                for x in lanes {
                    far = max(far, x);
                }
                self.reach = far * f.dz;
            }
        }
    }

    /// The watertight test of lane `l` of chunk `c` against the triangles of `leaf`, one per
    /// lane, exactly as `triangle::intersect` computes it; pairs that need the f64 edge
    /// recompute (an edge function exactly 0) go through `intersect` itself, and so does every
    /// triangle for a lane with its own axis permutation. Candidates (closer than the best hit,
    /// or tied with it) are rare: they are offered one by one, so exact ties compare triangle
    /// indices.
    #[inline(always)]
    fn intersect_leaf<V: Lanes>(
        &mut self,
        c: usize,
        l: usize,
        leaf: &LeafLanes<V>,
        scene: &Traversed,
    ) {
        if self.scalar[c] >> l & 1 != 0 {
            for j in 0..leaf.count {
                self.intersect_exact(c, l, scene, leaf.first + j as u32);
            }
            return;
        }
        let [kx, ky, kz] = self.perm;
        let s = V::splat;
        let p = &leaf.p;
        let test = Watertight::new(
            [
                [p[0][kx], p[0][ky], p[0][kz]],
                [p[1][kx], p[1][ky], p[1][kz]],
                [p[2][kx], p[2][ky], p[2][kz]],
            ],
            [s(self.okx[c][l]), s(self.oky[c][l]), s(self.okz[c][l])],
            [s(self.sx[c][l]), s(self.sy[c][l]), s(self.sz[c][l])],
            [s(self.tmin[c][l]), s(self.tmax[c][l])],
        );
        let valid = (1u32 << leaf.count) - 1;
        if self.any_hit {
            // Any hit stops the ray: no distance to compare (so no division), and a hit found
            // in lanes makes the exact tests of the edge pairs moot.
            if valid & !test.miss.bits() != 0 {
                self.offer(c, l, [0.0; 4], 0, 0);
                return;
            }
        } else {
            let mut take = test.t.le(s(self.t[c][l])).and_not(test.miss).bits() & valid;
            if take != 0 {
                let [t, u, v, magnitude] = test.candidates();
                while take != 0 {
                    let j = take.trailing_zeros() as usize;
                    take &= take - 1;
                    let cull = cull_bound(t[j], magnitude[j]);
                    let slot = leaf.first + j as u32;
                    self.offer(c, l, [t[j], u[j], v[j], cull], leaf.ids[j], slot);
                }
            }
        }
        let mut rest = test.on_edge.bits() & valid;
        while rest != 0 {
            let j = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            self.intersect_exact(c, l, scene, leaf.first + j as u32);
        }
    }

    /// The scalar `intersect` of lane `l` of chunk `c` against the triangle at `slot`.
    #[inline(never)]
    fn intersect_exact(&mut self, c: usize, l: usize, scene: &Traversed, slot: u32) {
        let ray = &self.rays[c * LANES + l];
        let tri = &scene.tris[slot as usize];
        if let Some(h) = intersect(ray, &RayShear::new(ray.direction), tri) {
            let id = scene.ids[slot as usize];
            self.offer(c, l, [h.t, h.u, h.v, h.cull], id, slot);
        }
    }

    /// Makes `[t, u, v, cull]` on triangle `id` the best hit of lane `l` of chunk `c` if it is
    /// `closer` than the best so far.
    #[inline(always)]
    fn offer(&mut self, c: usize, l: usize, [t, u, v, cull]: [f32; 4], id: u32, slot: u32) {
        if self.any_hit {
            self.valid[c] &= !(1 << l);
            self.occluded[c] |= 1 << l;
            return;
        }
        if closer(t, id, self.t[c][l], self.id[c][l]) {
            self.t[c][l] = t;
            self.u[c][l] = u;
            self.v[c][l] = v;
            self.id[c][l] = id;
            self.slot[c][l] = slot;
            self.cull[c][l] = min(cull, self.cull[c][l]);
        }
    }

    /// The best hit of each ray.
    #[inline(always)]
    fn write(&self, hits: &mut [Option<Hit>]) {
        for (i, hit) in hits.iter_mut().enumerate() {
            let (c, l) = (i / LANES, i % LANES);
            *hit = (self.id[c][l] != u32::MAX).then(|| Hit {
                t: self.t[c][l],
                u: self.u[c][l],
                v: self.v[c][l],
                triangle: self.id[c][l],
                slot: self.slot[c][l],
            });
        }
    }
}

/// The smallest lane of `lo` and the largest of `hi`.
#[inline(always)]
fn lanes_range<V: Lanes>([lo, hi]: [V; 2]) -> [f32; 2] {
    let (mut a, mut b) = ([0.0; LANES], [0.0; LANES]);
    lo.store(&mut a);
    hi.store(&mut b);
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for l in 0..LANES {
        (lo, hi) = (lo.min(a[l]), hi.max(b[l]));
    }
    [lo, hi]
}
