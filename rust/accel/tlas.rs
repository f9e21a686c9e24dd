//! The tree over instances (the TLAS): a binned SAH build over the instances' render-space
//! boxes, one instance per leaf, in both layouts: obvhs's CWBVH for single rays and the binary
//! packet tree (`packet.rs`) for packets.
//!
//! Data flow: `instanced.rs` hands `Tlas::build` one box per instance it places and walks the
//! result: single rays through `cwbvh` (obvhs's `traverse!` with `bvh::intersect_node`),
//! packets through `packet` (`PacketBvh::descend`); both name instances by their index in the
//! boxes given.
//!
//! Why SAH rather than the PLOC the BLASes use: the tree is small (2N - 1 nodes for N
//! instances) and every ray pays its quality at the top of the traversal; instance boxes vary
//! in size and overlap, where the surface area heuristic (binned, Wald 2007: 16 bins per axis
//! over the centroids' extent, each split costed as `A_left N_left + A_right N_right`) places
//! splits that Morton-order clustering does not. Splits go down to one instance per leaf, so
//! a leaf is one transform and one BLAS.

use glam::Vec3A;
use obvhs::{
    aabb::Aabb,
    bvh2::{node::Bvh2Node, Bvh2},
    cwbvh::{bvh2_to_cwbvh::bvh2_to_cwbvh, CwBvh},
};

use crate::accel::packet::PacketBvh;

/// Bins per axis of the SAH sweep.
const BINS: usize = 16;

/// The tree over instance boxes in its two layouts.
#[derive(Default)]
pub(crate) struct Tlas {
    /// For single rays; leaf primitive `i` is box `cwbvh.primitive_indices[i]`.
    pub(crate) cwbvh: CwBvh,
    /// For packets; leaf slot `s` is box `order[s]`.
    pub(crate) packet: PacketBvh,
    /// Box index of each packet leaf slot.
    pub(crate) order: Vec<u32>,
}

impl Tlas {
    /// Builds over `boxes` (any number; an empty tree for none).
    pub(crate) fn build(boxes: &[Aabb]) -> Tlas {
        if boxes.is_empty() {
            return Tlas::default();
        }
        let bvh2 = sah(boxes);
        let cwbvh = bvh2_to_cwbvh(&bvh2, 1, true, false);
        let (packet, order) = PacketBvh::with_leaves_of(&bvh2, 1);
        Tlas {
            cwbvh,
            packet,
            order,
        }
    }

    /// The box around everything, if there is anything.
    pub(crate) fn bounds(&self) -> Option<Aabb> {
        (!self.cwbvh.nodes.is_empty()).then_some(self.cwbvh.total_aabb)
    }
}

/// The surface area of `b` (half of it: only ratios matter).
fn half_area(b: &Aabb) -> f32 {
    let d = (b.max - b.min).max(Vec3A::ZERO);
    d.x * d.y + d.y * d.z + d.z * d.x
}

/// A binary tree over `boxes` in obvhs's layout (node 0 the root, children side by side,
/// leaves naming one position of `primitive_indices` each), split by binned SAH.
fn sah(boxes: &[Aabb]) -> Bvh2 {
    let centre = |i: u32| boxes[i as usize].center();
    let mut indices: Vec<u32> = (0..boxes.len() as u32).collect();
    let mut nodes = vec![Bvh2Node::default()];
    // (node, first, end) ranges of `indices` still to split.
    let mut todo = vec![(0usize, 0usize, indices.len())];
    let mut depth = vec![1usize];
    let mut max_depth = 1;
    while let (Some((node, first, end)), Some(level)) = (todo.pop(), depth.pop()) {
        max_depth = max_depth.max(level);
        let range = &mut indices[first..end];
        let bounds = range
            .iter()
            .fold(Aabb::empty(), |b, &i| b.union(&boxes[i as usize]));
        if range.len() == 1 {
            nodes[node] = Bvh2Node::new(bounds, 1, first as u32);
            continue;
        }
        let (lo, hi) = range
            .iter()
            .fold((Vec3A::INFINITY, Vec3A::NEG_INFINITY), |(lo, hi), &i| {
                (lo.min(centre(i)), hi.max(centre(i)))
            });
        let mid = match best_split(boxes, range, lo, hi) {
            // Partition by bin: the left side is the bins below the split.
            Some((axis, split)) => {
                let bin = |i: u32| bin_of(centre(i)[axis], lo[axis], hi[axis]);
                let mut left = 0;
                for k in 0..range.len() {
                    if bin(range[k]) < split {
                        range.swap(k, left);
                        left += 1;
                    }
                }
                left
            }
            // Every centroid in one bin (instances on top of each other): halves of the list.
            None => range.len() / 2,
        };
        let children = nodes.len();
        nodes.extend([Bvh2Node::default(); 2]);
        nodes[node] = Bvh2Node::new(bounds, 0, children as u32);
        todo.extend([
            (children, first, first + mid),
            (children + 1, first + mid, end),
        ]);
        depth.extend([level + 1; 2]);
    }
    Bvh2 {
        nodes,
        primitive_indices: indices,
        max_depth,
        ..Bvh2::default()
    }
}

/// The bin of centroid coordinate `c` in `[lo, hi]`.
#[inline(always)]
fn bin_of(c: f32, lo: f32, hi: f32) -> usize {
    let k = ((c - lo) / (hi - lo) * BINS as f32) as usize;
    k.min(BINS - 1)
}

/// The axis and the first bin of the right side of the cheapest binned split of `range`
/// (centroids within `[lo, hi]`), if some split leaves both sides non-empty.
fn best_split(boxes: &[Aabb], range: &[u32], lo: Vec3A, hi: Vec3A) -> Option<(usize, usize)> {
    let mut best: Option<(f32, usize, usize)> = None;
    for axis in 0..3 {
        if hi[axis] <= lo[axis] {
            continue;
        }
        let mut bins = [(Aabb::empty(), 0u32); BINS];
        for &i in range {
            let b = &boxes[i as usize];
            let k = bin_of(b.center()[axis], lo[axis], hi[axis]);
            bins[k] = (bins[k].0.union(b), bins[k].1 + 1);
        }
        // Costs of the left sides (bins below k), then sweep the right sides.
        let mut left = [0.0f32; BINS];
        let (mut acc, mut count) = (Aabb::empty(), 0u32);
        for k in 1..BINS {
            acc = acc.union(&bins[k - 1].0);
            count += bins[k - 1].1;
            left[k] = if count == 0 {
                f32::NAN
            } else {
                half_area(&acc) * count as f32
            };
        }
        let (mut acc, mut count) = (Aabb::empty(), 0u32);
        for k in (1..BINS).rev() {
            acc = acc.union(&bins[k].0);
            count += bins[k].1;
            let cost = left[k] + half_area(&acc) * count as f32;
            // NaN (an empty left side) never compares below; an empty right side is skipped.
            if count > 0 && best.map_or(cost.is_finite(), |(c, ..)| cost < c) {
                best = Some((cost, axis, k));
            }
        }
    }
    best.map(|(_, axis, k)| (axis, k))
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::accel::triangle::tests::Rng;

    fn cube(c: Vec3A, half: f32) -> Aabb {
        Aabb::new(c - half, c + half)
    }

    /// Checks that `bvh2` holds every box once, one per leaf, and that each node's box holds
    /// its children's; returns the SAH cost (sum of inner nodes' areas over the root's).
    fn check(bvh2: &Bvh2, boxes: &[Aabb]) -> f32 {
        let mut seen = vec![false; boxes.len()];
        let mut todo = vec![0usize];
        let mut cost = 0.0;
        while let Some(i) = todo.pop() {
            let n = &bvh2.nodes[i];
            if n.prim_count > 0 {
                assert_eq!(n.prim_count, 1);
                let b = bvh2.primitive_indices[n.first_index as usize] as usize;
                assert!(!seen[b]);
                seen[b] = true;
                assert_eq!((n.aabb.min, n.aabb.max), (boxes[b].min, boxes[b].max));
                continue;
            }
            cost += half_area(&n.aabb);
            for c in [n.first_index as usize, n.first_index as usize + 1] {
                let m = &bvh2.nodes[c];
                assert!(n.aabb.min.cmple(m.aabb.min).all() && m.aabb.max.cmple(n.aabb.max).all());
                todo.push(c);
            }
        }
        assert!(seen.iter().all(|&s| s));
        cost / half_area(&bvh2.nodes[0].aabb)
    }

    #[test]
    fn sah_trees_hold_every_box_once() {
        let mut rng = Rng(9);
        for n in [1usize, 2, 3, 17, 1000] {
            let boxes: Vec<Aabb> = (0..n)
                .map(|_| {
                    let c = Vec3A::new(rng.f32(), rng.f32(), rng.f32()) * 100.0;
                    cube(c, 0.5 + 3.0 * rng.f32())
                })
                .collect();
            let tlas = Tlas::build(&boxes);
            check(&sah(&boxes), &boxes);
            assert_eq!(tlas.order.len(), n);
            assert_eq!(tlas.cwbvh.primitive_indices.len(), n);
        }
        // Instances on top of each other: no split separates them, halves do.
        let same = vec![cube(Vec3A::ONE, 1.0); 9];
        check(&sah(&same), &same);
    }

    #[test]
    fn sah_beats_a_split_down_the_middle_on_clustered_boxes() {
        // Two dense clusters far apart and a sparse line between: the SAH tree's inner nodes
        // cover less area than one that halves the list in input order.
        let mut rng = Rng(4);
        let mut boxes = Vec::new();
        for k in 0..300 {
            let c = match k % 3 {
                0 => Vec3A::new(rng.f32(), rng.f32(), rng.f32()),
                1 => Vec3A::new(rng.f32(), rng.f32(), rng.f32()) + Vec3A::splat(50.0),
                _ => Vec3A::splat(rng.f32() * 50.0),
            };
            boxes.push(cube(c, 0.1));
        }
        let sah_cost = check(&sah(&boxes), &boxes);
        // The same tree shape over the input order, split in the middle.
        let mut nodes = vec![Bvh2Node::default()];
        let mut todo = vec![(0usize, 0usize, boxes.len())];
        while let Some((node, first, end)) = todo.pop() {
            let b = boxes[first..end]
                .iter()
                .fold(Aabb::empty(), |a, b| a.union(b));
            if end - first == 1 {
                nodes[node] = Bvh2Node::new(b, 1, first as u32);
                continue;
            }
            let (c, mid) = (nodes.len(), (first + end) / 2);
            nodes.extend([Bvh2Node::default(); 2]);
            nodes[node] = Bvh2Node::new(b, 0, c as u32);
            todo.extend([(c, first, mid), (c + 1, mid, end)]);
        }
        let naive = Bvh2 {
            nodes,
            primitive_indices: (0..boxes.len() as u32).collect(),
            ..Bvh2::default()
        };
        let naive_cost = check(&naive, &boxes);
        assert!(sah_cost < 0.5 * naive_cost, "{sah_cost} vs {naive_cost}");
    }
}
