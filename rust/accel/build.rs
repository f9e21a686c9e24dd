//! Building a `Bvh`'s trees: one PLOC build gives the packet tree and, when asked, the CWBVH
//! (`Bvh::single_rays` asks for it on demand: it is about half of a build's time), and large
//! meshes are built in spatial parts, in parallel, joined under merge nodes.
//!
//! Data flow: `bvh.rs` hands the non-degenerate triangles to `build`, which returns both trees
//! and the leaf order the triangles are then stored in; `geometry.rs` calls
//! `release_free_memory` once all of a scene's trees are built.
//!
//! obvhs builds a binary BVH with PLOC and then converts it to the 8-wide CWBVH in one
//! single-threaded recursive pass whose cost table holds 7 entries per binary node; for 4M
//! triangles the builder and converter together peak at about 250 bytes per triangle. Above
//! `SPLIT_ABOVE` triangles, `build` instead splits the triangles at the median of their
//! centroids along the longest axis until every part holds at most `CHUNK`, builds each
//! part's trees on its own (in parallel, so the conversion uses every core and only the parts
//! in flight hold builder memory), and joins the parts' roots under 8-wide merge nodes. The
//! top levels are then median splits rather than PLOC's clustering: a tree of the same depth,
//! slightly different shape. The traversal, and so every hit, is the same either way.

use glam::Vec3A;
use obvhs::{
    aabb::Aabb,
    bvh2::{reinsertion::ReinsertionOptimizer, Bvh2},
    cwbvh::{bvh2_to_cwbvh::bvh2_to_cwbvh, node::CwBvhNode, CwBvh},
    ploc::PlocBuilder,
    triangle::Triangle,
    BvhBuildParams,
};
use rayon::prelude::*;

use crate::accel::packet::PacketBvh;

/// Most triangles built as one part: 2^15, whose builder holds about 12 MB. Small parts also
/// leave less freed builder memory resident (the allocator keeps more of bigger parts'): a
/// 1080p render of the 4M-triangle knot from Python (arrays, mesh, BVH, frame) peaks at less
/// than half the memory of building it whole. Against parts of 2^16, the 1M-triangle knot
/// builds in 0.90x the time and the 4M one in 0.96x, and both trace as fast (frames within 2%,
/// alternated in one process).
pub const CHUNK: usize = 1 << 15;

/// Up to this many triangles the tree is built whole: their builder memory is small, and
/// PLOC's top levels trace a little faster than median splits (the bunny's camera rays about
/// 5% faster than in two parts).
pub const SPLIT_ABOVE: usize = 1 << 18;

/// The CWBVH and the binary packet tree over `tris[kept[i]]`, `i` in `0..kept.len()`, and
/// their leaf order: slot `s` holds triangle `kept[order[s]]`, the packet tree's leaves are
/// runs of slots, and the CWBVH's `primitive_indices` name slots.
pub(crate) fn build(
    tris: &[[Vec3A; 3]],
    kept: &[u32],
    params: BvhBuildParams,
    cwbvh: bool,
) -> (Option<CwBvh>, PacketBvh, Vec<u32>) {
    let chunk = if kept.len() <= SPLIT_ABOVE {
        kept.len()
    } else {
        CHUNK
    };
    build_in_parts(tris, kept, (params, cwbvh), chunk)
}

/// `build` with parts of at most `chunk` triangles.
/// The CWBVH only when `cwbvh` (without it the build skips obvhs's conversion, about half of
/// its time).
fn build_in_parts(
    tris: &[[Vec3A; 3]],
    kept: &[u32],
    (params, cwbvh): (BvhBuildParams, bool),
    chunk: usize,
) -> (Option<CwBvh>, PacketBvh, Vec<u32>) {
    let gather = |ids: &[u32]| -> Vec<Triangle> {
        ids.iter()
            .map(|&i| {
                let [v0, v1, v2] = tris[kept[i as usize] as usize];
                Triangle { v0, v1, v2 }
            })
            .collect()
    };
    // Both trees of one build, in the packet tree's leaf order; the CWBVH names the slot of
    // each of its primitives (the first, when spatial splits repeat a triangle).
    let trees = |prims: &[Triangle]| {
        let bvh2 = build_bvh2(prims, params);
        let mut wide = cwbvh.then(|| to_cwbvh(&bvh2, params));
        let (packet, order) = PacketBvh::new(&bvh2);
        drop(bvh2);
        if let Some(wide) = &mut wide {
            let mut slot_of_prim = vec![u32::MAX; prims.len()];
            for (slot, &p) in order.iter().enumerate().rev() {
                slot_of_prim[p as usize] = slot as u32;
            }
            for p in &mut wide.primitive_indices {
                *p = slot_of_prim[*p as usize];
            }
        }
        (wide, packet, order)
    };
    if kept.len() <= chunk {
        let all: Vec<u32> = (0..kept.len() as u32).collect();
        return trees(&gather(&all));
    }
    // Median splits along the longest centroid axis, into 2^levels parts of at most `chunk`,
    // on (centroid, index) records: the selection then reads memory in order.
    let levels = (kept.len().div_ceil(chunk))
        .next_power_of_two()
        .trailing_zeros();
    let mut records: Vec<([f32; 3], u32)> = kept
        .par_iter()
        .enumerate()
        .map(|(i, &k)| {
            let [a, b, c] = tris[k as usize];
            ((a + b + c).to_array(), i as u32)
        })
        .collect();
    let part = kept.len().div_ceil(1 << levels);
    split(&mut records, levels, part);
    let order: Vec<u32> = records.iter().map(|r| r.1).collect();
    drop(records);
    let parts: Vec<(Option<CwBvh>, PacketBvh, Vec<u32>)> = order
        .par_chunks(part)
        .map(|ids| {
            let (mut bvh, packet, mut leaves) = trees(&gather(ids));
            for p in &mut leaves {
                *p = ids[*p as usize];
            }
            // obvhs reserves one node per triangle; a part keeps about one in six. The
            // allocator hands out memory the part's builder just touched, so unused capacity
            // is resident: without this the parts of the 4M knot would hold 280 MB more.
            if let Some(bvh) = &mut bvh {
                bvh.nodes.shrink_to_fit();
            }
            (bvh, packet, leaves)
        })
        .collect();
    drop(order);
    // Part c's slots start after the slots of the parts before it, in both trees.
    let mut cwbvhs = Vec::with_capacity(parts.len());
    let mut packets = Vec::with_capacity(parts.len());
    let mut order = Vec::with_capacity(kept.len());
    for (cwbvh, packet, leaves) in parts {
        packets.push((packet, order.len() as u32));
        order.extend_from_slice(&leaves);
        cwbvhs.extend(cwbvh);
    }
    // The parts' builders are freed by now, and the packet join frees each part as it copies
    // it: handing those pages back before each join allocates its whole tree keeps the two
    // joins from stacking.
    release_free_memory();
    let packet = PacketBvh::join(packets);
    release_free_memory();
    (cwbvh.then(|| join(cwbvhs)), packet, order)
}

/// Hands memory the build freed back to the operating system (called before the joins of a
/// build in parts and once a scene's trees are built).
///
/// glibc raises its mmap threshold after large frees, so the builder's temporaries of a big
/// mesh come from the heap arenas, and their freed pages stay resident (48 MiB after building
/// the 4M-triangle knot). It is not called after every part: a trim per part would cost
/// about a fifth of the build's time for a slightly lower peak. Elsewhere than Linux with
/// glibc this does nothing.
pub fn release_free_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        extern "C" {
            fn malloc_trim(pad: usize) -> i32;
        }
        // SAFETY: malloc_trim only releases memory glibc's allocator holds as free.
        unsafe {
            malloc_trim(0);
        }
    }
}

/// Reorders `records` so that each of its runs of `part` (the last one shorter) is one side
/// of `levels` median splits of the centroids.
fn split(records: &mut [([f32; 3], u32)], levels: u32, part: usize) {
    if levels == 0 || records.len() < 2 {
        return;
    }
    let (lo, hi) = records
        .iter()
        .fold((Vec3A::INFINITY, Vec3A::NEG_INFINITY), |(lo, hi), r| {
            let c = Vec3A::from_array(r.0);
            (lo.min(c), hi.max(c))
        });
    let extent = hi - lo;
    let axis = if extent.x >= extent.y && extent.x >= extent.z {
        0
    } else if extent.y >= extent.z {
        1
    } else {
        2
    };
    // Cut at a multiple of `part`, so the runs line up with the caller's `par_chunks(part)`.
    let mid = (part << (levels - 1)).min(records.len() - 1);
    records.select_nth_unstable_by(mid, |a, b| a.0[axis].total_cmp(&b.0[axis]));
    let (left, right) = records.split_at_mut(mid);
    rayon::join(
        || split(left, levels - 1, part),
        || split(right, levels - 1, part),
    );
}

/// One CWBVH over the parts: merge nodes (each over up to 8 consecutive parts or merge
/// nodes) first, level by level from the root, then each part's nodes. Each part names its
/// own slots from 0: they are offset by the slots of the parts before it.
fn join(parts: Vec<CwBvh>) -> CwBvh {
    // Boxes per level, from the parts' roots up to the single root.
    let mut levels: Vec<Vec<Aabb>> = vec![parts.iter().map(|p| p.total_aabb).collect()];
    while levels.last().is_some_and(|l| l.len() > 1) {
        let below = levels.last().unwrap();
        let up = below
            .chunks(8)
            .map(|c| c.iter().fold(Aabb::empty(), |a, b| a.union(b)))
            .collect();
        levels.push(up);
    }
    // Merge node `j` of level `l` covers items `8j..8j + 8` of level `l - 1`; `rank[l - 1]`
    // gives each of those its place among its siblings (the order of their slots).
    let mut merged: Vec<Vec<CwBvhNode>> = vec![Vec::new(); levels.len()];
    let mut rank: Vec<Vec<usize>> = levels.iter().map(|l| vec![0; l.len()]).collect();
    for l in 1..levels.len() {
        for (j, group) in levels[l - 1].chunks(8).enumerate() {
            let (node, ranks) = merge_node(group);
            merged[l].push(node);
            rank[l - 1][8 * j..8 * j + group.len()].copy_from_slice(&ranks[..group.len()]);
        }
    }
    // Node index of the first item of each level, the root level first; item `i` of level `l`
    // sits at `first[l] + 8 (i / 8) + rank[l][i]`.
    let mut first = vec![0usize; levels.len()];
    let mut next = 0;
    for (l, items) in levels.iter().enumerate().rev() {
        first[l] = next;
        next += items.len();
    }
    let at = |l: usize, i: usize| first[l] + 8 * (i / 8) + rank[l][i];
    // All the nodes at once: growing by doubling would copy, and keep, the tree several times.
    let total = next + parts.iter().map(|p| p.nodes.len() - 1).sum::<usize>();
    let mut nodes = Vec::with_capacity(total);
    nodes.resize(next, CwBvhNode::default());
    for l in 1..levels.len() {
        for (j, &node) in merged[l].iter().enumerate() {
            nodes[at(l, j)] = CwBvhNode {
                child_base_idx: (first[l - 1] + 8 * j) as u32,
                ..node
            };
        }
    }
    let total_aabb = levels.last().unwrap()[0];
    let mut primitive_indices =
        Vec::with_capacity(parts.iter().map(|p| p.primitive_indices.len()).sum());
    let uses_spatial_splits = parts.iter().any(|p| p.uses_spatial_splits);
    for (c, part) in parts.into_iter().enumerate() {
        // Part node k lands at `at(0, c)` (its root) or `rest + k - 1`; no node points to a
        // part's root but the merge node above it.
        let rest = nodes.len() as u32;
        let prims = primitive_indices.len() as u32;
        let relocate = |mut n: CwBvhNode| {
            n.child_base_idx = rest + n.child_base_idx.saturating_sub(1);
            n.primitive_base_idx += prims;
            n
        };
        nodes[at(0, c)] = relocate(part.nodes[0]);
        nodes.extend(part.nodes[1..].iter().map(|&n| relocate(n)));
        primitive_indices.extend(part.primitive_indices.iter().map(|&p| p + prims));
    }
    CwBvh {
        nodes,
        primitive_indices,
        total_aabb,
        exact_node_aabbs: None,
        uses_spatial_splits,
    }
}

/// A CWBVH node whose children, all internal, are `children` (at most 8 boxes), and the
/// place of each child among them in storage (children are stored in slot order: the
/// traversal counts `imask` bits below a slot to find a child). Quantisation as obvhs's
/// converter (Ylitie et al. 2017): the node keeps its minimum corner and a power-of-two step
/// per axis, each child box 8-bit multiples of the step rounded outward. Slots are assigned
/// greedily by the direction of each child's centre from the node's (obvhs's
/// `order_children`), so traversal visits near children first. `child_base_idx` is left 0.
fn merge_node(children: &[Aabb]) -> (CwBvhNode, [usize; 8]) {
    let aabb = children.iter().fold(Aabb::empty(), |a, b| a.union(b));
    let e = ((aabb.max - aabb.min).max(Vec3A::splat(1e-20)) * (1.0 / 255.0))
        .log2()
        .ceil()
        .exp2();
    let rcp_e = 1.0 / e;
    let mut node = CwBvhNode {
        p: aabb.min.into(),
        e: [e.x, e.y, e.z].map(|c| (c.to_bits() >> 23) as u8),
        ..Default::default()
    };
    // Greedy slot assignment: cheapest (child, slot) pair first, cost = d_slot . (c - centre).
    let centre = aabb.center();
    let direction = |s: usize| {
        Vec3A::new(
            if s & 0b100 != 0 { -1.0 } else { 1.0 },
            if s & 0b010 != 0 { -1.0 } else { 1.0 },
            if s & 0b001 != 0 { -1.0 } else { 1.0 },
        )
    };
    let mut slot_of = [usize::MAX; 8];
    let mut filled = [false; 8];
    for _ in 0..children.len() {
        let mut best = (f32::INFINITY, usize::MAX, usize::MAX);
        for (c, child) in children.iter().enumerate() {
            if slot_of[c] != usize::MAX {
                continue;
            }
            for s in (0..8).filter(|&s| !filled[s]) {
                let cost = direction(s).dot(child.center() - centre);
                if best.1 == usize::MAX || cost < best.0 {
                    best = (cost, c, s);
                }
            }
        }
        slot_of[best.1] = best.2;
        filled[best.2] = true;
    }
    let mut ranks = [0usize; 8];
    for (c, child) in children.iter().enumerate() {
        let s = slot_of[c];
        ranks[c] = (0..s).filter(|&t| filled[t]).count();
        let lo = ((child.min - aabb.min) * rcp_e)
            .floor()
            .clamp(Vec3A::ZERO, Vec3A::splat(255.0));
        let hi = ((child.max - aabb.min) * rcp_e)
            .ceil()
            .clamp(Vec3A::ZERO, Vec3A::splat(255.0));
        node.child_min_x[s] = lo.x as u8;
        node.child_min_y[s] = lo.y as u8;
        node.child_min_z[s] = lo.z as u8;
        node.child_max_x[s] = hi.x as u8;
        node.child_max_y[s] = hi.y as u8;
        node.child_max_z[s] = hi.z as u8;
        node.child_meta[s] = (24 + s as u8) | 0b0010_0000;
        node.imask |= 1 << s;
    }
    (node, ranks)
}

/// The binary BVH of obvhs's `build_cwbvh_from_tris` (PLOC, then reinsertion), which
/// `PacketBvh` and `to_cwbvh` convert.
fn build_bvh2(prims: &[Triangle], params: BvhBuildParams) -> Bvh2 {
    use obvhs::splits::split_aabbs_preset;
    let mut bvh2 = if params.pre_split {
        let mut aabbs: Vec<_> = prims.iter().map(|t| t.aabb()).collect();
        let areas = aabbs.iter().map(|a| a.half_area());
        let largest = areas.clone().fold(0.0f32, f32::max);
        let avg = areas.sum::<f32>() / aabbs.len() as f32;
        let mut indices: Vec<u32> = (0..prims.len() as u32).collect();
        split_aabbs_preset(&mut aabbs, &mut indices, prims, avg, largest);
        PlocBuilder::with_capacity(aabbs.len()).build(
            params.ploc_search_distance,
            &aabbs,
            indices,
            params.sort_precision,
            params.search_depth_threshold,
        )
    } else {
        PlocBuilder::with_capacity(prims.len()).build(
            params.ploc_search_distance,
            prims,
            (0..prims.len() as u32).collect(),
            params.sort_precision,
            params.search_depth_threshold,
        )
    };
    bvh2.uses_spatial_splits = params.pre_split;
    ReinsertionOptimizer::default().run(&mut bvh2, params.reinsertion_batch_ratio, None);
    bvh2
}

/// obvhs's conversion to the CWBVH, without its debug-build validation (which dominates test
/// time on real meshes); tests call `CwBvh::validate` themselves on small inputs.
fn to_cwbvh(bvh2: &Bvh2, params: BvhBuildParams) -> CwBvh {
    bvh2_to_cwbvh(bvh2, params.max_prims_per_leaf.clamp(1, 3), true, false)
}

#[cfg(test)]
mod tests {
    use super::*;

    use obvhs::ray::RayHit;

    use crate::accel::triangle::new_ray;
    use crate::accel::triangle::tests::Rng;
    use crate::num::simd::Simd;

    #[test]
    fn trees_built_in_parts_find_the_same_hits() {
        // A bumpy sphere of 2 x 96 x 48 triangles, in 1, 4 (one merge node) and 64 parts (two
        // levels of merge nodes).
        let (nu, nv) = (96usize, 48usize);
        let p = |i: usize, j: usize| {
            let (th, ph) = (
                std::f32::consts::PI * j as f32 / nv as f32,
                std::f32::consts::TAU * i as f32 / nu as f32,
            );
            let r = 1.0 + 0.1 * (5.0 * ph).sin() * (3.0 * th).cos();
            Vec3A::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin()) * r
        };
        let mut tris = Vec::new();
        for j in 0..nv {
            for i in 0..nu {
                tris.push([p(i, j), p(i, j + 1), p(i + 1, j + 1)]);
                tris.push([p(i, j), p(i + 1, j + 1), p(i + 1, j)]);
            }
        }
        // Leave out every seventh triangle, as zero-area ones are left out.
        let kept: Vec<u32> = (0..tris.len() as u32).filter(|i| i % 7 != 3).collect();
        let prims: Vec<Triangle> = kept
            .iter()
            .map(|&i| {
                let [v0, v1, v2] = tris[i as usize];
                Triangle { v0, v1, v2 }
            })
            .collect();
        let params = BvhBuildParams::fast_build();
        // The CWBVH of a build with `primitive_indices` naming `prims` again, not slots.
        let by_prim = |(cwbvh, _, order): &(Option<CwBvh>, PacketBvh, Vec<u32>)| {
            let mut c = cwbvh.clone().expect("built with the CWBVH");
            for p in &mut c.primitive_indices {
                *p = order[*p as usize];
            }
            c
        };
        let whole_build = build_in_parts(&tris, &kept, (params, true), kept.len());
        let whole = by_prim(&whole_build);
        let mut rng = Rng(99);
        let rays: Vec<_> = (0..3000)
            .map(|_| {
                let o = Vec3A::new(rng.f32(), rng.f32(), rng.f32()) * 6.0 - 3.0;
                let t = Vec3A::new(rng.f32(), rng.f32(), rng.f32()) - 0.5;
                new_ray(o, (t - o).normalize(), 0.0, f32::INFINITY)
            })
            .collect();
        let trace = |bvh: &CwBvh| -> Vec<(u32, f32)> {
            rays.iter()
                .map(|ray| {
                    let mut hit = RayHit::none();
                    bvh.ray_traverse(*ray, &mut hit, |r, slot| {
                        prims[bvh.primitive_indices[slot] as usize].intersect(r)
                    });
                    (
                        bvh.primitive_indices
                            .get(hit.primitive_id as usize)
                            .copied()
                            .unwrap_or(u32::MAX),
                        hit.t,
                    )
                })
                .collect()
        };
        let want = trace(&whole);
        assert!(want.iter().filter(|h| h.0 != u32::MAX).count() > 1000);
        for chunk in [kept.len() / 4 + 1, kept.len() / 60] {
            let build = build_in_parts(&tris, &kept, (params, true), chunk);
            // The joined packet tree finds what the whole one finds, ray by ray.
            let packet_hits = |(_, p, order): &(Option<CwBvh>, PacketBvh, Vec<u32>)| {
                let ids: Vec<u32> = order.iter().map(|&p| kept[p as usize]).collect();
                let leaf_tris: Vec<_> = ids.iter().map(|&i| tris[i as usize]).collect();
                let mut hits = vec![None; rays.len()];
                p.closest_hits(Simd::Portable, &leaf_tris, &ids, &rays, &mut hits);
                hits.iter()
                    .map(|h| h.map(|h| (h.triangle, h.t.to_bits())))
                    .collect::<Vec<_>>()
            };
            assert_eq!(
                packet_hits(&build),
                packet_hits(&whole_build),
                "chunk {chunk}"
            );
            // Both trees name every slot once.
            let mut slots = build.0.as_ref().unwrap().primitive_indices.clone();
            slots.sort_unstable();
            assert!(slots.iter().copied().eq(0..prims.len() as u32));
            let parts = by_prim(&build);
            let report = parts.validate(&prims, false);
            assert_eq!(
                report.discovered_primitives.len(),
                prims.len(),
                "chunk {chunk}"
            );
            assert_eq!(parts.primitive_indices.len(), prims.len());
            assert_eq!(trace(&parts), want, "chunk {chunk}");
        }
    }
}
