//! The Verlet neighbour list with a skin, and its pair loop: every pair within the grid cutoff
//! once, in a fixed order, on the state arrays themselves.
//!
//! **Rebuild.** The particles are binned on cells of at least the list cutoff
//! r_list = r_grid + skin (`cells.rs`, x-major), the state arrays are permuted into that cell
//! order, and for each particle i the half stencil of its cell — its own cell from i + 1, then
//! (cx, cy+1), (cx+1, cy−1), (cx+1, cy), (cx+1, cy+1) — is walked and every j with
//! |r_i − r_j| < r_list (through the stencil's periodic shift) is listed, in that order; then
//! i itself fills its last group of four (at least one group per particle: a pair at r² = 0,
//! which every scan rejects). The positions of the rebuild are kept in `State::x_ref`, `y_ref`.
//! Stencil cells next to each other in the cell order and seen through the same shift are one
//! run of indices, so they are tested as one (`VerletList::spans`: in the bulk two runs per
//! particle, not five); the list is the same, in the same order.
//!
//! **Rule.** Let d_i be particle i's displacement since the last rebuild (minimum image) and s
//! any vector common to all particles. The list is rebuilt when some |d_i − s| exceeds skin/2 —
//! otherwise |r_ij(now)| ≤ |r_ij(rebuild)| + |d_i − s| + |d_j − s|, so every pair closer than
//! r_grid now was closer than r_list = r_grid + skin at the rebuild and the list still holds
//! every interacting pair — and at every step that is a multiple of `Model::sort_every`. The
//! test takes s = 0 first (one pass, which also finds the displacements' range), and only if
//! that fails s = the middle of the range along each axis, so a fluid carried by a
//! flow is judged by how far its particles moved apart, not by how far the flow carried them
//! all: in a developed Poiseuille flow at f = 0.06 (mean 3 rc/τ) the list lasted 9.8 steps
//! instead of 5.6 with s = 0, at f = 0.5 (mean 25 rc/τ) 2 steps instead of 1 (2026-12-22,
//! docs/decisions.md). The reductions (min, max) are exact and taken over fixed chunks, so the
//! test does not depend on the thread count. A box too small for three list cells shrinks the
//! skin (to at least 0: then the list is rebuilt whenever the particles moved apart).
//!
//! **Restart.** The list is a function of the reference positions and the array order only: an
//! engine built from a snapshot that carries `x_ref`, `y_ref` bins the references (already in
//! cell order, so the stable sort keeps the order) and rebuilds the very same list, so that a
//! run continues bitwise between two rebuilds. Without references the engine rebuilds from the
//! positions.
//!
//! **Strips.** The pairs of particle i belong to the strip of i's cell column at the rebuild
//! (`parallel::Strips`). The arrays are in x-major cell order, so a strip's particles are one
//! index range, and its pairs' j lie in that range or in the first column of the next strip (as
//! indices, whatever the particles did since). So the even strips run in parallel, then the odd
//! ones, and each force slot receives its terms in the same order on any thread count.
//!
//! **Evaluation.** Each listed pair takes the minimum image of r_i − r_j (a compare and a
//! select per axis: |r_i − r_j| < lx since positions lie in [0, lx)), is accepted when
//! 0 < r² < the largest grid cutoff², and is compacted branch-free into a batch whose noise and
//! forces `pairs` evaluates (SIMD where the CPU has AVX2). The AVX2 candidate scan runs over a
//! strip's groups of four in one loop (i moves on after its last group), loads four
//! listed j at a time and computes the same dx, dy, r² with the same IEEE operations as the
//! scalar loop, and pushes the accepted lanes in list order, so both paths make the same
//! batches and trajectories do not depend on the CPU. On the AVX-512 path (`SimdPath::Avx512`)
//! the scan takes two groups (eight entries) at a time, each half with its own i, and
//! compresses the accepted lanes in a register; its batches hold the same pairs in the same
//! order, flushed at other places, which changes no sum (each force slot still receives its
//! terms in list order, and a pair's result does not depend on its lane).

use super::cells::{CellList, Grid};
use super::work::{ForcePtrs, Work, LANES};
use crate::domain::Domain;
use crate::forces::PairParams;
use crate::model::{Model, PairPrecision};
use crate::pairs::{self, PairBatch, PairEnv, PairOut, BATCH};
use crate::parallel::{pass_chunk, pass_chunks, Pool};
use crate::rng::Noise;
use crate::state::State;

/// What the pair loop needs besides the particles and the list.
pub(crate) struct PairSetup<'a> {
    pub domain: Domain,
    /// The grid table (long pairs masked), `nk × nk`.
    pub params: &'a [PairParams],
    pub nk: usize,
    pub seed: u32,
    pub step: u64,
    pub noise: Noise,
    /// The arithmetic of the pair kernel (`pairs/mixed.rs` for `Mixed`).
    pub precision: PairPrecision,
    /// Whether any kind pair has γ⊥ > 0 (full FDPD; otherwise the Groot–Warren kernel).
    pub transverse: bool,
    /// Whether to take the AVX2 paths where the CPU has them (false forces the scalar paths).
    pub simd: bool,
}

/// The list of one strip: particles `i0..i1`, each with its neighbours in `j` (in order),
/// padded with i itself to one or more whole groups of four entries (a pair at r² = 0, which
/// every scan rejects); `last` marks each particle's last group. `j` carries `PAD` padding
/// entries so that the AVX-512 scan, two groups at a time, may load a whole register past the
/// last group: they are the strip's last particle, the i of its last group, so those lanes are
/// self-pairs at r² = 0 that the scan would reject even if its mask did not (0 for an empty
/// strip, whose entries are never read).
#[derive(Debug, Clone, Default)]
struct StripList {
    i0: usize,
    i1: usize,
    j: Vec<u32>,
    /// Bit g (of word g / 64) set where group g of four entries is the last of its i.
    last: Vec<u64>,
}

/// Padding entries after a strip's neighbours: one register of the AVX-512 scan (8 indices),
/// of which it reads the first four past an odd count of groups.
const PAD: usize = 8;

/// The neighbour list, its cells and its rebuild rule.
pub(crate) struct VerletList {
    cells: CellList,
    /// The list cutoff r_grid + skin (the skin shrunk where the box is small).
    r_list: f64,
    /// The squared displacement beyond which the list is rebuilt ((skin/2)², a hair less).
    rebuild_disp2: f64,
    strips: Vec<StripList>,
    /// Rebuilds since this list was made.
    rebuilds: u64,
    domain: Domain,
}

/// A pass of the rebuild test (`VerletList::needs_rebuild`) over the whole groups of eight of
/// `range`: the largest |d − s|² of the displacements d since the rebuild (s = [0, 0] in the
/// first pass, where d − 0 is d bit for bit, and the middle of their range in the second), the
/// range (min dx, max dx, min dy, max dy) of the displacements, and where the groups end (the
/// caller takes the rest one at a time). The displacements are the scalar code's, operation by
/// operation (the minimum image by a masked add or subtract); min and max are exact, so the
/// values are the scalar passes' up to the sign of a zero, which no use of them can see (a
/// zero adds nothing to a square and moves no middle).
///
/// # Safety
/// The CPU has AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn pass_avx512(p: Pos4, d: Domain, s: [f64; 2]) -> (f64, [f64; 4], usize) {
    use std::arch::x86_64::*;
    let Pos4 { x, y, xr, yr } = p;
    let n = x.len();
    assert!(y.len() == n && xr.len() == n && yr.len() == n);
    let img = |v: __m512d, l: f64| {
        let (lv, h) = (_mm512_set1_pd(l), _mm512_set1_pd(0.5 * l));
        let hi = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(v, h);
        let lo = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(v, _mm512_set1_pd(-(0.5 * l)));
        let r = _mm512_mask_add_pd(v, lo, v, lv);
        _mm512_mask_sub_pd(r, hi, v, lv)
    };
    let (sx, sy) = (_mm512_set1_pd(s[0]), _mm512_set1_pd(s[1]));
    let mut m = _mm512_setzero_pd();
    let (mut x0, mut x1) = (
        _mm512_set1_pd(f64::INFINITY),
        _mm512_set1_pd(f64::NEG_INFINITY),
    );
    let (mut y0, mut y1) = (x0, x1);
    let mut i = 0;
    while i + 8 <= n {
        // SAFETY: i + 8 <= n, the length of every slice read.
        let ld = |a: &[f64]| _mm512_loadu_pd(a.as_ptr().add(i));
        let dx = img(_mm512_sub_pd(ld(x), ld(xr)), d.lx);
        let dy = _mm512_sub_pd(ld(y), ld(yr));
        let dy = if d.periodic_y { img(dy, d.ly) } else { dy };
        let (ex, ey) = (_mm512_sub_pd(dx, sx), _mm512_sub_pd(dy, sy));
        m = _mm512_max_pd(
            m,
            _mm512_add_pd(_mm512_mul_pd(ex, ex), _mm512_mul_pd(ey, ey)),
        );
        (x0, x1) = (_mm512_min_pd(x0, dx), _mm512_max_pd(x1, dx));
        (y0, y1) = (_mm512_min_pd(y0, dy), _mm512_max_pd(y1, dy));
        i += 8;
    }
    let r = [
        _mm512_reduce_min_pd(x0),
        _mm512_reduce_max_pd(x1),
        _mm512_reduce_min_pd(y0),
        _mm512_reduce_max_pd(y1),
    ];
    (_mm512_reduce_max_pd(m), r, i)
}

/// The positions and the reference positions of some particles (slices of one length).
#[derive(Clone, Copy)]
pub(crate) struct Pos4<'a> {
    pub(crate) x: &'a [f64],
    pub(crate) y: &'a [f64],
    pub(crate) xr: &'a [f64],
    pub(crate) yr: &'a [f64],
}

impl<'a> Pos4<'a> {
    /// The particles `r` of `st` (which has reference positions).
    pub(crate) fn of(st: &'a State, r: std::ops::Range<usize>) -> Pos4<'a> {
        Pos4 {
            x: &st.x[r.clone()],
            y: &st.y[r.clone()],
            xr: &st.x_ref[r.clone()],
            yr: &st.y_ref[r],
        }
    }

    /// Particle k's displacement since the rebuild (the minimum image across periodic sides).
    #[inline(always)]
    fn disp(&self, k: usize, d: Domain) -> (f64, f64) {
        let dx = image(self.x[k] - self.xr[k], d.lx, 0.5 * d.lx);
        let dy = self.y[k] - self.yr[k];
        let dy = if d.periodic_y {
            image(dy, d.ly, 0.5 * d.ly)
        } else {
            dy
        };
        (dx, dy)
    }
}

/// The first pass of the rebuild test over some particles: the largest squared displacement
/// since the rebuild (`m`, the plain rule's), and the displacements' range (min dx, max dx,
/// min dy, max dy). Joined by max and min, which are exact and do not depend on the order, so
/// the whole system's reach is the same however its particles were split (by chunks, threads,
/// or by the drift around the bounce-back's candidates).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Reach {
    pub(crate) m: f64,
    pub(crate) r: [f64; 4],
}

impl Reach {
    /// Of no particle.
    pub(crate) const NONE: Reach = Reach {
        m: 0.0,
        r: [
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ],
    };

    /// Of the particles of both.
    pub(crate) fn join(self, q: Reach) -> Reach {
        let r = self.r;
        Reach {
            m: self.m.max(q.m),
            r: [
                r[0].min(q.r[0]),
                r[1].max(q.r[1]),
                r[2].min(q.r[2]),
                r[3].max(q.r[3]),
            ],
        }
    }

    /// Of the particles `p`; `vector`: eight at a time (the CPU must have AVX-512F), the same
    /// values as one at a time (up to the sign of a zero, which no use can see).
    pub(crate) fn of(p: Pos4, d: Domain, vector: bool) -> Reach {
        let mut q = Reach::NONE;
        let mut start = 0;
        #[cfg(target_arch = "x86_64")]
        if vector {
            // SAFETY: the caller says the CPU has AVX-512F; the slices' lengths are checked
            // inside.
            let (m, r, done) = unsafe { pass_avx512(p, d, [0.0; 2]) };
            (q, start) = (Reach { m, r }, done);
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = vector;
        for k in start..p.x.len() {
            let (dx, dy) = p.disp(k, d);
            let r = q.r;
            q.m = q.m.max(dx * dx + dy * dy);
            q.r = [r[0].min(dx), r[1].max(dx), r[2].min(dy), r[3].max(dy)];
        }
        q
    }
}

/// The minimum image of a coordinate difference `d` in (−l, l) (`h` = l/2).
#[inline(always)]
fn image(d: f64, l: f64, h: f64) -> f64 {
    if d > h {
        d - l
    } else if d < -h {
        d + l
    } else {
        d
    }
}

impl VerletList {
    /// Bytes of the list's buffers: (the pair lists, the cells and sort order).
    pub(crate) fn heap_bytes(&self) -> (usize, usize) {
        let lists = self
            .strips
            .iter()
            .map(|s| 4 * s.j.capacity() + 8 * s.last.capacity())
            .sum();
        (lists, self.cells.heap_bytes())
    }

    /// Entries of the pair lists (the self entries that fill each particle's last group
    /// included, the `PAD` tail excluded).
    pub(crate) fn entries(&self) -> usize {
        self.strips.iter().map(|s| s.j.len() - PAD).sum()
    }

    /// The list of a model (empty until `rebuild`).
    pub(crate) fn new(model: &Model) -> VerletList {
        let cut = model.grid_cutoff();
        let mut r_list = (cut + model.skin).min(model.lx / 3.0);
        if model.periodic_y {
            r_list = r_list.min(model.ly / 3.0);
        }
        let skin = (r_list - cut).max(0.0);
        // a hair below skin/2, so that the round-off of the cell assignment never matters
        let half = (0.5 * skin - 1e-9 * r_list).max(0.0);
        let grid = Grid::with_edge(model, r_list);
        VerletList {
            cells: CellList::new(grid),
            r_list,
            rebuild_disp2: half * half,
            strips: Vec::new(),
            rebuilds: 0,
            domain: Domain::of(model),
        }
    }

    /// Rebuilds since this list was made.
    pub(crate) fn rebuilds(&self) -> u64 {
        self.rebuilds
    }

    /// Whether some particle moved more than skin/2 since the last rebuild, measured from the
    /// middle of all displacements' range (module docs), or there are no reference positions.
    pub(crate) fn needs_rebuild(&self, pool: &Pool, st: &State, d: Domain) -> bool {
        let n = st.len();
        if st.x_ref.len() != n || self.strips.is_empty() {
            return true;
        }
        // first the plain rule (s = 0) and the displacements' range along each axis
        let vector = pairs::simd_path() == pairs::SimdPath::Avx512;
        let reach = pool
            .map(pass_chunks(n), |c| {
                Reach::of(Pos4::of(st, pass_chunk(c, n)), d, vector)
            })
            .into_iter()
            .fold(Reach::NONE, Reach::join);
        self.needs_rebuild_from(pool, st, d, reach)
    }

    /// [`VerletList::needs_rebuild`] with its first pass done: `reach` is every particle's (the
    /// drift computes it as it goes, `integrate/drift.rs`). The second pass measures from the
    /// middle (mx, my) of the range; it is skipped where no particle can fail it: the largest
    /// |fl(dx − mx)| over a range [r0, r1] is max(fl(r1 − mx), fl(mx − r0)), since rounding is
    /// monotone, and so is the pass's fl(fl(ex²) + fl(ey²)), so that value of the range's
    /// corners bounds every particle's. Below the threshold the pass would answer no, so the
    /// decision is the same bit for bit.
    pub(crate) fn needs_rebuild_from(
        &self,
        pool: &Pool,
        st: &State,
        d: Domain,
        reach: Reach,
    ) -> bool {
        let n = st.len();
        if st.x_ref.len() != n || self.strips.is_empty() {
            return true;
        }
        if reach.m <= self.rebuild_disp2 {
            return false;
        }
        // then from the middle of the range
        let r = reach.r;
        let (mx, my) = (0.5 * (r[0] + r[1]), 0.5 * (r[2] + r[3]));
        let (ax, ay) = ((r[1] - mx).max(mx - r[0]), (r[3] - my).max(my - r[2]));
        if ax * ax + ay * ay <= self.rebuild_disp2 {
            return false;
        }
        let vector = pairs::simd_path() == pairs::SimdPath::Avx512;
        let max = pool.map(pass_chunks(n), |c| {
            let p = Pos4::of(st, pass_chunk(c, n));
            let (mut m, mut start) = (0.0f64, 0);
            #[cfg(target_arch = "x86_64")]
            if vector {
                // SAFETY: the CPU has AVX-512F; the slices' lengths are checked inside.
                let (mv, _, done) = unsafe { pass_avx512(p, d, [mx, my]) };
                (m, start) = (mv, done);
            }
            for k in start..p.x.len() {
                let (dx, dy) = p.disp(k, d);
                let (dx, dy) = (dx - mx, dy - my);
                m = m.max(dx * dx + dy * dy);
            }
            m
        });
        max.into_iter().fold(0.0, f64::max) > self.rebuild_disp2
    }

    /// Sorts `st` into the cell order of its positions (`from_ref`: of its reference
    /// positions, which are kept) and lists the pairs; without `from_ref` the positions become
    /// the references. The caller re-indexes the identifiers (the arrays moved).
    /// `simd` allows the AVX2 scan of the candidates (the list is the same either way);
    /// `scratch` is a buffer the re-sort gathers through and `order` one for the sort order, at
    /// least as long as the state (the contents of both are lost).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn rebuild(
        &mut self,
        pool: &Pool,
        threads: usize,
        st: &mut State,
        from_ref: bool,
        simd: bool,
        scratch: &mut [f64],
        order: &mut [u32],
    ) {
        if from_ref {
            self.cells.bin(pool, threads, &st.x_ref, &st.y_ref, order);
        } else {
            self.cells.bin(pool, threads, &st.x, &st.y, order);
        }
        let order = &order[..st.len()];
        if order.iter().enumerate().any(|(k, &i)| i as usize != k) {
            st.permute(order, scratch);
        }
        if !from_ref {
            st.x_ref.clone_from(&st.x);
            st.y_ref.clone_from(&st.y);
        }
        let (xr, yr) = (st.x_ref.as_slice(), st.y_ref.as_slice());
        // refilled in place: the lists keep their buffers from one rebuild to the next, so a
        // rebuild neither holds two lists at once nor goes back to the allocator
        let mut lists = std::mem::take(&mut self.strips);
        lists.resize_with(self.cells.strips.len(), StripList::default);
        self.cells
            .strips
            .for_each_mut(pool, &mut lists, |list, c0, c1| {
                self.list_strip(list, c0, c1, xr, yr, simd)
            });
        self.strips = lists;
        self.rebuilds += 1;
    }

    /// Refills `list` with the list of the particles in cell columns [c0, c1) (positions of
    /// the rebuild), with the candidate test the CPU allows (`simd`).
    fn list_strip(
        &self,
        list: &mut StripList,
        c0: usize,
        c1: usize,
        x: &[f64],
        y: &[f64],
        simd: bool,
    ) {
        let cols = Cols {
            c0,
            c1,
            pos: Pos { x, y },
        };
        #[cfg(target_arch = "x86_64")]
        if simd {
            // SAFETY: the paths are chosen only where the CPU has their features.
            match pairs::simd_path() {
                pairs::SimdPath::Avx512 => return unsafe { self.list_strip_avx512(list, cols) },
                pairs::SimdPath::Avx2 => return unsafe { self.list_strip_avx2(list, cols) },
                pairs::SimdPath::Scalar => {}
            }
        }
        let _ = simd;
        self.list_strip_with(list, cols, Near::Scalar)
    }

    /// `list_strip_with` compiled for AVX-512, so that the candidate test inlines into it.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn list_strip_avx512(&self, list: &mut StripList, cols: Cols) {
        self.list_strip_with(list, cols, Near::Avx512)
    }

    /// `list_strip_with` compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn list_strip_avx2(&self, list: &mut StripList, cols: Cols) {
        self.list_strip_with(list, cols, Near::Avx2)
    }

    /// The list of the strip of cell columns [c0, c1): for each particle i, the candidates of
    /// its cell's `spans` (its own cell from i + 1 first), then i itself to fill its last group.
    #[inline(always)]
    fn list_strip_with(&self, list: &mut StripList, cols: Cols, way: Near) {
        let Cols { c0, c1, pos } = cols;
        let Pos { x, y } = pos;
        let g = self.cells.grid;
        let cs = &self.cells.cell_start;
        let r2 = self.r_list * self.r_list;
        let (i0, i1) = (cs[c0 * g.ncy] as usize, cs[c1 * g.ncy] as usize);
        let StripList {
            i0: l0,
            i1: l1,
            j,
            last,
        } = list;
        (*l0, *l1) = (i0, i1);
        j.clear();
        last.clear();
        // about 7.5 neighbours per particle in the paper fluid (half the pairs within
        // r_grid + skin); grown by at most an eighth at a time (`reserve_some`)
        j.reserve_exact(8 * (i1 - i0) + PAD);
        for cx in c0..c1 {
            for cy in 0..g.ncy {
                let c = cx * g.ncy + cy;
                let (s0, s1) = (cs[c] as usize, cs[c + 1] as usize);
                if s0 == s1 {
                    continue;
                }
                let (spans, ns) = self.spans(cx, cy);
                let most: usize = spans[..ns].iter().map(|s| s.t1 - s.t0).sum();
                for i in s0..s1 {
                    // room for every candidate, the vector tests' whole last stores and the
                    // fill, made here once: with a possible reallocation inside the candidate
                    // tests, the probe's values went through the stack and their reload
                    // missed the store forwarding (13 % of a rebuild)
                    reserve_some(j, most + (ns + 1) * 2 * LANES);
                    let first = j.len();
                    for (k, s) in spans[..ns].iter().enumerate() {
                        // the first span starts with i's own cell: from i + 1
                        let t0 = if k == 0 { i + 1 } else { s.t0 };
                        let q = Probe {
                            xi: x[i] - s.sx,
                            yi: y[i] - s.sy,
                            pos,
                            r2,
                        };
                        near(j, q, t0, s.t1, way);
                    }
                    // one or more whole groups of four: i itself fills the last one (a pair at
                    // r² = 0, which every scan rejects), so that the AVX2 scan runs over the
                    // strip's groups in one loop, i advancing at the end of its last group
                    let listed = j.len() - first;
                    let fill = if listed == 0 {
                        LANES
                    } else {
                        (LANES - listed % LANES) % LANES
                    };
                    j.extend(std::iter::repeat_n(i as u32, fill));
                    let g = j.len() / LANES - 1;
                    if last.len() <= g / 64 {
                        last.resize(g / 64 + 1, 0);
                    }
                    last[g / 64] |= 1 << (g % 64);
                }
            }
        }
        reserve_some(j, PAD);
        j.extend([i1.saturating_sub(1) as u32; PAD]);
        // the buffers are kept for the next rebuild: no more than a quarter unused
        if j.capacity() > j.len() + j.len() / 4 {
            j.shrink_to(j.len() + j.len() / 8);
        }
    }

    /// The candidates of the particles of cell (cx, cy), as runs of particle indices each seen
    /// through one periodic shift, in the order of the half stencil (module docs): the cell
    /// itself, (cx, cy+1), (cx+1, cy−1), (cx+1, cy), (cx+1, cy+1). Neighbouring cells of one
    /// shift are neighbouring index ranges in the x-major order, and a run [a, b) followed by
    /// [b, c) is the run [a, c) in the same order, so such cells are joined: in the bulk a
    /// particle's candidates are two runs (its column from itself up, the next column's three
    /// cells) instead of five, and the list is the same.
    #[inline(always)]
    fn spans(&self, cx: usize, cy: usize) -> ([Span; 5], usize) {
        let g = self.cells.grid;
        let cs = &self.cells.cell_start;
        let (box_x, box_y) = (self.domain.lx, self.domain.ly);
        let periodic_y = self.domain.periodic_y;
        let (cxn, sxn) = if cx + 1 == g.ncx {
            (0, box_x)
        } else {
            (cx + 1, 0.0)
        };
        let up = if cy + 1 < g.ncy {
            Some((cy + 1, 0.0))
        } else if periodic_y {
            Some((0, box_y))
        } else {
            None
        };
        let down = if cy > 0 {
            Some((cy - 1, 0.0))
        } else if periodic_y {
            Some((g.ncy - 1, -box_y))
        } else {
            None
        };
        let stencil = [
            Some((cx, cy, 0.0, 0.0)),
            up.map(|(y, sy)| (cx, y, 0.0, sy)),
            down.map(|(y, sy)| (cxn, y, sxn, sy)),
            Some((cxn, cy, sxn, 0.0)),
            up.map(|(y, sy)| (cxn, y, sxn, sy)),
        ];
        let none = Span {
            t0: 0,
            t1: 0,
            sx: 0.0,
            sy: 0.0,
        };
        let (mut out, mut n) = ([none; 5], 0);
        for (k, (ncx, ncy, sx, sy)) in stencil.into_iter().flatten().enumerate() {
            let c = ncx * g.ncy + ncy;
            let s = Span {
                t0: cs[c] as usize,
                t1: cs[c + 1] as usize,
                sx,
                sy,
            };
            // the own cell stays, even when i is its last particle (its run then starts at
            // its end); an empty neighbour cell adds nothing
            if k > 0 && s.t0 == s.t1 {
                continue;
            }
            match out[..n].last_mut() {
                Some(p) if p.t1 == s.t0 && p.sx == s.sx && p.sy == s.sy => p.t1 = s.t1,
                _ => {
                    out[n] = s;
                    n += 1;
                }
            }
        }
        (out, n)
    }
}

/// The positions a list is made of (those of the rebuild).
#[derive(Clone, Copy)]
struct Pos<'a> {
    x: &'a [f64],
    y: &'a [f64],
}

/// The cell columns [c0, c1) of a strip and the positions its list is made of.
#[derive(Clone, Copy)]
struct Cols<'a> {
    c0: usize,
    c1: usize,
    pos: Pos<'a>,
}

/// A run [t0, t1) of candidate particle indices, seen through the periodic shift (sx, sy).
#[derive(Clone, Copy)]
struct Span {
    t0: usize,
    t1: usize,
    sx: f64,
    sy: f64,
}

/// Makes room for `more` entries of `j`, growing its buffer by at least an eighth of its
/// length at a time rather than doubling it (a list's buffers live as long as the list).
#[inline(always)]
fn reserve_some(j: &mut Vec<u32>, more: usize) {
    if j.capacity() - j.len() < more {
        j.reserve_exact(more.max(j.len() / 8));
    }
}

/// How `near` tests a cell's candidates; every way lists the same candidates in the same order.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Near {
    /// One at a time.
    Scalar,
    /// Four at a time, then one at a time (the CPU has AVX2).
    Avx2,
    /// Eight at a time, the last ones masked, so a cell of up to eight particles (the paper
    /// fluid has about five) is one step (the CPU has AVX-512F).
    Avx512,
}

/// A point whose neighbours `near` lists: those k with (xi − x_k)² + (yi − y_k)² < r2.
#[derive(Clone, Copy)]
struct Probe<'a> {
    xi: f64,
    yi: f64,
    pos: Pos<'a>,
    r2: f64,
}

impl<'a> Probe<'a> {
    /// (xi, yi, x, y, r2).
    #[inline(always)]
    fn parts(self) -> (f64, f64, &'a [f64], &'a [f64], f64) {
        (self.xi, self.yi, self.pos.x, self.pos.y, self.r2)
    }
}

/// Appends to `j` every neighbour k of `q` in [t0, t1), in k order; the vector ways use the
/// same IEEE operations per candidate. `j` must have room for t1 − t0 + 2 `LANES` more entries
/// (the vector ways store whole registers; a reallocation in here sent the probe's values
/// through the stack, bench/RESULTS.md).
#[inline(always)]
fn near(j: &mut Vec<u32>, q: Probe, t0: usize, t1: usize, way: Near) {
    let (xi, yi, x, y, r2) = q.parts();
    let mut k = t0;
    #[cfg(target_arch = "x86_64")]
    match way {
        // SAFETY: Avx2 and Avx512 are chosen only where the CPU has them; the loads stay below
        // t1 <= len (the AVX-512 ones masked there).
        Near::Avx2 => k = unsafe { near_avx2(j, xi, yi, r2, x, y, t0, t1) },
        Near::Avx512 => {
            unsafe { near_avx512(j, xi, yi, r2, x, y, t0, t1) };
            return;
        }
        Near::Scalar => {}
    }
    let _ = way;
    for k in k..t1 {
        let (dx, dy) = (xi - x[k], yi - y[k]);
        if dx * dx + dy * dy < r2 {
            j.push(k as u32);
        }
    }
}

/// `near` over the whole groups of four from t0; returns where the scalar tail starts. The
/// probe comes as scalars, as in `near_avx512`: three f64 in one aggregate (a struct, an
/// array) are passed through memory, and their reload was the stall `near` documents.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn near_avx2(
    j: &mut Vec<u32>,
    xi: f64,
    yi: f64,
    r2: f64,
    x: &[f64],
    y: &[f64],
    t0: usize,
    t1: usize,
) -> usize {
    use std::arch::x86_64::*;
    assert!(t1 <= x.len() && t1 <= y.len());
    assert!(j.capacity() - j.len() >= t1.saturating_sub(t0) + LANES);
    let (vxi, vyi, vr2) = (_mm256_set1_pd(xi), _mm256_set1_pd(yi), _mm256_set1_pd(r2));
    let p = j.as_mut_ptr();
    let mut len = j.len();
    let mut k = t0;
    while k + LANES <= t1 {
        // SAFETY: k + LANES <= t1 <= the slices' lengths.
        let dx = _mm256_sub_pd(vxi, _mm256_loadu_pd(x.as_ptr().add(k)));
        let dy = _mm256_sub_pd(vyi, _mm256_loadu_pd(y.as_ptr().add(k)));
        let d2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
        let bits = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(d2, vr2)) as usize;
        let kv = _mm_add_epi32(_mm_set1_epi32(k as i32), _mm_setr_epi32(0, 1, 2, 3));
        let kc = compress32(kv, bits);
        // SAFETY: the capacity holds len + LANES entries (reserved above, len grows by at most
        // LANES per group and by the accepted ones only).
        _mm_storeu_si128(p.add(len) as *mut __m128i, kc);
        len += bits.count_ones() as usize;
        k += LANES;
    }
    // SAFETY: entries below len were written above (or were there), len <= capacity.
    j.set_len(len);
    k
}

/// `near` eight candidates at a time over all of [t0, t1), the last group's missing lanes
/// masked off (a masked load reads nothing there).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
unsafe fn near_avx512(
    j: &mut Vec<u32>,
    xi: f64,
    yi: f64,
    r2: f64,
    x: &[f64],
    y: &[f64],
    t0: usize,
    t1: usize,
) {
    use std::arch::x86_64::*;
    assert!(t1 <= x.len() && t1 <= y.len());
    assert!(j.capacity() - j.len() >= t1.saturating_sub(t0) + 2 * LANES);
    let (vxi, vyi, vr2) = (_mm512_set1_pd(xi), _mm512_set1_pd(yi), _mm512_set1_pd(r2));
    let lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 0, 0, 0, 0, 0, 0, 0, 0);
    let p = j.as_mut_ptr();
    let mut len = j.len();
    let mut k = t0;
    while k < t1 {
        let m: __mmask8 = if t1 - k >= 8 {
            0xFF
        } else {
            (1u8 << (t1 - k)) - 1
        };
        // SAFETY: the lanes at k + 8 > t1 are masked off, and a masked load does not touch them.
        let dx = _mm512_sub_pd(vxi, _mm512_maskz_loadu_pd(m, x.as_ptr().add(k)));
        let dy = _mm512_sub_pd(vyi, _mm512_maskz_loadu_pd(m, y.as_ptr().add(k)));
        let d2 = _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy));
        let ok = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(m, d2, vr2);
        let kv = _mm512_add_epi32(_mm512_set1_epi32(k as i32), lane);
        // compressed register to register, then one whole store (a compress to memory is slow
        // on AMD's cores), the accepted indices first
        let kc = _mm512_maskz_compress_epi32(ok as __mmask16, kv);
        // SAFETY: the capacity holds len + 8 entries (reserved above; len grows by the accepted
        // ones only, at most 8 a group, and the reserve covers every group).
        _mm256_storeu_si256(p.add(len) as *mut __m256i, _mm512_castsi512_si256(kc));
        len += ok.count_ones() as usize;
        k += 8;
    }
    // SAFETY: entries below len were written above (or were there), len <= capacity.
    j.set_len(len);
}

/// For a 4-bit lane mask, the 32-bit lane indices that move the selected 64-bit lanes to the
/// front in order (`vpermd`).
#[cfg(target_arch = "x86_64")]
const COMPRESS64: [[u32; 8]; 16] = compress_table();

/// For a 4-bit lane mask, the byte indices that move the selected 32-bit lanes of a 128-bit
/// register to the front in order (`pshufb`: one in-lane instruction, where `vpermd` crosses
/// the 256-bit register's halves, three micro-ops on Zen 1).
#[cfg(target_arch = "x86_64")]
const COMPRESS8: [[u8; 16]; 16] = compress_bytes();

/// The lanes set in the 4-bit mask `m`, in order, and how many there are.
#[cfg(target_arch = "x86_64")]
const fn selected(m: usize) -> ([usize; 4], usize) {
    let (mut lanes, mut k, mut lane) = ([0; 4], 0, 0);
    while lane < 4 {
        if m & (1 << lane) != 0 {
            lanes[k] = lane;
            k += 1;
        }
        lane += 1;
    }
    (lanes, k)
}

#[cfg(target_arch = "x86_64")]
const fn compress_table() -> [[u32; 8]; 16] {
    let mut t = [[0u32; 8]; 16];
    let mut m = 0;
    while m < 16 {
        let (lanes, n) = selected(m);
        let mut k = 0;
        while k < n {
            t[m][2 * k] = 2 * lanes[k] as u32;
            t[m][2 * k + 1] = 2 * lanes[k] as u32 + 1;
            k += 1;
        }
        m += 1;
    }
    t
}

#[cfg(target_arch = "x86_64")]
const fn compress_bytes() -> [[u8; 16]; 16] {
    let mut t = [[0u8; 16]; 16];
    let mut m = 0;
    while m < 16 {
        let (lanes, n) = selected(m);
        let mut b = 0;
        while b < 4 * n {
            t[m][b] = (4 * lanes[b / 4] + b % 4) as u8;
            b += 1;
        }
        m += 1;
    }
    t
}

/// The selected 32-bit lanes of `v` (mask bits 0..4) moved to the front, in order.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn compress32(v: std::arch::x86_64::__m128i, bits: usize) -> std::arch::x86_64::__m128i {
    use std::arch::x86_64::*;
    _mm_shuffle_epi8(
        v,
        _mm_loadu_si128(COMPRESS8[bits & 15].as_ptr() as *const __m128i),
    )
}

/// Read-only context of the pair loop.
struct PairCtx<'a> {
    x: &'a [f64],
    y: &'a [f64],
    id: &'a [u32],
    kind: &'a [u8],
    w: &'a Work,
    lx: f64,
    ly: f64,
    periodic_y: bool,
    params: &'a [PairParams],
    nk: usize,
    r2_max: f64,
    seed: u32,
    step: u64,
    noise: Noise,
    precision: PairPrecision,
    simd: bool,
    /// Whether the AVX-512 scan runs (on the AVX-512 path; `simd` is then also set).
    avx512: bool,
}

struct Batch {
    i: [u32; BATCH],
    j: [u32; BATCH],
    p: PairBatch,
    out: PairOut,
}

impl Batch {
    fn new() -> Batch {
        Batch {
            i: [0; BATCH],
            j: [0; BATCH],
            p: PairBatch::default(),
            out: PairOut::default(),
        }
    }
}

impl VerletList {
    /// Adds the pair forces of the list to the force slots of `work` (positions, identifiers and
    /// kinds from `st`, predicted velocities from `work`): the strips in two phases (even strips
    /// in parallel, then odd ones); returns Σ r·F^C, summed in strip order.
    pub(crate) fn add_pair_forces(
        &self,
        pool: &Pool,
        st: &State,
        work: &mut Work,
        s: &PairSetup,
    ) -> f64 {
        // the scan accepts pairs within the largest cutoff of the grid table (long pairs are
        // masked there, so they must not widen it)
        let r2_max = s
            .params
            .iter()
            .map(|p| p.r_cut * p.r_cut)
            .fold(0.0, f64::max);
        let out = work.force_ptrs();
        let ctx = PairCtx {
            x: &st.x,
            y: &st.y,
            id: &st.id,
            kind: &st.kind,
            w: work,
            lx: s.domain.lx,
            ly: s.domain.ly,
            periodic_y: s.domain.periodic_y,
            params: s.params,
            nk: s.nk,
            r2_max,
            seed: s.seed,
            step: s.step,
            noise: s.noise,
            precision: s.precision,
            simd: s.simd && pairs::have_avx2(),
            avx512: s.simd && pairs::simd_path() == pairs::SimdPath::Avx512,
        };
        let transverse = s.transverse;
        let strips = &self.strips;
        // one batch per task group, not per strip: a new one is cleared (about 25 KB; 1.2 % of
        // an fdpd-walls step in `memset` when each strip made its own), and what it holds
        // between strips is never read (`strip`)
        let strip_virial = self.cells.strips.run(
            pool,
            || Box::new(Batch::new()),
            |b, k| {
                if transverse {
                    ctx.strip::<true>(b, &strips[k], &out)
                } else {
                    ctx.strip::<false>(b, &strips[k], &out)
                }
            },
        );
        strip_virial.iter().sum()
    }
}

impl<'a> PairCtx<'a> {
    /// Fills the batch's identifiers, kind pairs, velocity differences and mean spins of its
    /// first `n` lanes from `i`, `j` (`prepare_avx2` where the CPU has AVX2, the rest here).
    #[inline(always)]
    fn prepare(&self, b: &mut Batch, n: usize) {
        let w = self.w;
        let (id, kind, v) = (self.id, self.kind, &w.v[..]);
        let len = id.len();
        assert!(kind.len() == len && v.len() >= len);
        let mut from = 0;
        #[cfg(target_arch = "x86_64")]
        if self.simd {
            // SAFETY: simd is set only when the CPU has AVX2.
            from = unsafe { self.prepare_avx2(b, n) };
        }
        for l in from..n {
            let (i, j) = (b.i[l] as usize, b.j[l] as usize);
            debug_assert!(i < len && j < len);
            // SAFETY: the list holds indices below the particle count only (it is built from the
            // cell list's slots of this state), and every array above has that length.
            let (a, c, ki, kj, vxi, vxj, vyi, vyj, wi, wj) = unsafe {
                (
                    *id.get_unchecked(i),
                    *id.get_unchecked(j),
                    *kind.get_unchecked(i),
                    *kind.get_unchecked(j),
                    v.get_unchecked(i).0[0],
                    v.get_unchecked(j).0[0],
                    v.get_unchecked(i).0[1],
                    v.get_unchecked(j).0[1],
                    v.get_unchecked(i).0[2],
                    v.get_unchecked(j).0[2],
                )
            };
            b.p.id_lo[l] = a.min(c);
            b.p.id_hi[l] = a.max(c);
            b.p.kp[l] = (ki as usize * self.nk + kj as usize) as u32;
            b.p.dvx[l] = vxi - vxj;
            b.p.dvy[l] = vyi - vyj;
            b.p.wbar[l] = 0.5 * (wi + wj);
        }
    }

    /// Evaluates the batched pairs (noise and kernel in `pairs`, SIMD where allowed), then the
    /// scatter in lane order, after [`PairCtx::prepare`].
    #[inline(always)]
    fn flush<const T: bool>(&self, b: &mut Batch, out: &ForcePtrs, virial: &mut f64) {
        let n = b.p.n.min(BATCH);
        self.prepare(b, n);
        let env = PairEnv {
            params: self.params,
            seed: self.seed,
            step: self.step,
            noise: self.noise,
            precision: self.precision,
        };
        pairs::evaluate::<T>(&env, &b.p, &mut b.out, self.simd);
        // SAFETY: i lies in the running strip's index range and j in it or in the first column
        // of the next strip (module docs); no strip running now touches them. simd is set only
        // when the CPU has AVX2.
        #[cfg(target_arch = "x86_64")]
        if self.simd {
            unsafe { scatter_avx2::<T>(b, n, out, virial) };
            b.p.n = 0;
            return;
        }
        unsafe { scatter::<T>(b, n, out, virial) };
        b.p.n = 0;
    }

    /// Appends the pair when 0 < r² < the largest cutoff² (branch-free compaction).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn push<const T: bool>(
        &self,
        b: &mut Batch,
        out: &ForcePtrs,
        virial: &mut f64,
        i: usize,
        j: usize,
        dx: f64,
        dy: f64,
    ) {
        let r2 = dx * dx + dy * dy;
        let l = b.p.n;
        b.i[l] = i as u32;
        b.j[l] = j as u32;
        b.p.dx[l] = dx;
        b.p.dy[l] = dy;
        b.p.r2[l] = r2;
        b.p.n += (r2 < self.r2_max && r2 > 0.0) as usize;
        if b.p.n == BATCH {
            self.flush::<T>(b, out, virial);
        }
    }

    /// All listed pairs of a strip, in list order; returns Σ r·F^C. `b` is scratch: emptied
    /// here; what an earlier strip left past its pairs is never read as a result, and lanes
    /// past the batch's pairs take a valid lane's kind pair (`mixed::Params::lanes`).
    fn strip<const T: bool>(&self, b: &mut Batch, l: &StripList, out: &ForcePtrs) -> f64 {
        b.p.n = 0;
        #[cfg(target_arch = "x86_64")]
        if self.avx512 {
            // SAFETY: avx512 is set only when the CPU has AVX-512F.
            return unsafe { self.strip_avx512::<T>(b, l, out) };
        }
        #[cfg(target_arch = "x86_64")]
        if self.simd {
            // SAFETY: simd is set only when the CPU has AVX2.
            return unsafe { self.strip_avx2::<T>(b, l, out) };
        }
        let mut virial = 0.0;
        let (hx, hy) = (0.5 * self.lx, 0.5 * self.ly);
        let mut i = l.i0;
        for g in 0..(l.j.len() - PAD) / LANES {
            let (xi, yi) = (self.x[i], self.y[i]);
            for &j in &l.j[LANES * g..LANES * (g + 1)] {
                let j = j as usize;
                let dx = image(xi - self.x[j], self.lx, hx);
                let dy = yi - self.y[j];
                let dy = if self.periodic_y {
                    image(dy, self.ly, hy)
                } else {
                    dy
                };
                self.push::<T>(b, out, &mut virial, i, j, dx, dy);
            }
            i += (l.last[g / 64] >> (g % 64)) as usize & 1;
        }
        self.flush::<T>(b, out, &mut virial);
        virial
    }

    /// `strip` with the AVX2 scan, the whole loop compiled for AVX2 (the scan inlined).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn strip_avx2<const T: bool>(
        &self,
        b: &mut Batch,
        l: &StripList,
        out: &ForcePtrs,
    ) -> f64 {
        let mut virial = 0.0;
        self.scan_avx2::<T>(b, out, &mut virial, l);
        self.flush::<T>(b, out, &mut virial);
        virial
    }

    /// The strip's list four entries at a time, in one loop over its groups (each group holds
    /// entries of one i; i moves on after its last group, `StripList::last`): the same dx, dy
    /// (minimum image by compare and select), r² and acceptance per lane as the scalar loop,
    /// the accepted lanes pushed in list order (so the batch is exactly the scalar path's). One
    /// loop rather than one per i: the end of an i's entries, at a varying count, was a
    /// mispredicted branch per particle (bench/RESULTS.md, 2026-12-22).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn scan_avx2<const T: bool>(
        &self,
        b: &mut Batch,
        out: &ForcePtrs,
        virial: &mut f64,
        list: &StripList,
    ) {
        use std::arch::x86_64::*;
        let (lx, hx) = (_mm256_set1_pd(self.lx), _mm256_set1_pd(0.5 * self.lx));
        let (nhx, ly) = (_mm256_set1_pd(-0.5 * self.lx), _mm256_set1_pd(self.ly));
        let (hy, nhy) = (
            _mm256_set1_pd(0.5 * self.ly),
            _mm256_set1_pd(-0.5 * self.ly),
        );
        let r2max = _mm256_set1_pd(self.r2_max);
        let zero = _mm256_setzero_pd();
        // r² goes to the batch for the double kernel only (the mixed one recomputes it in f32)
        let double = self.precision == PairPrecision::Double;
        let (px, py) = (self.x.as_ptr(), self.y.as_ptr());
        // the scalar `image`: d − l where d > h, d + l where d < −h (exclusive), else d
        let img = |d: __m256d, l: __m256d, h: __m256d, nh: __m256d| {
            let hi = _mm256_cmp_pd::<_CMP_GT_OQ>(d, h);
            let lo = _mm256_cmp_pd::<_CMP_LT_OQ>(d, nh);
            let r = _mm256_blendv_pd(d, _mm256_add_pd(d, l), lo);
            _mm256_blendv_pd(r, _mm256_sub_pd(d, l), hi)
        };
        let (js, last) = (&list.j[..], &list.last[..]);
        let groups = (js.len() - PAD) / LANES;
        assert!(last.len() * 64 >= groups && list.i1 <= self.x.len() && list.i1 <= self.y.len());
        let mut i = list.i0;
        for g in 0..groups {
            debug_assert!(i < list.i1);
            let k = LANES * g;
            // SAFETY: i < i1 (every particle of the strip has at least one group and i moves
            // on only after its last one); k + LANES <= the list's length; every entry is an
            // index below the arrays' length (the list is built from this state's slots).
            let (xi, yi) = (
                _mm256_broadcast_sd(&*px.add(i)),
                _mm256_broadcast_sd(&*py.add(i)),
            );
            let iv = _mm_set1_epi32(i as i32);
            let jv = _mm_loadu_si128(js.as_ptr().add(k) as *const __m128i);
            // the j side's positions by eight loads into the halves of two registers: the
            // values of two `vgatherdpd`, at a lower cost (bench/RESULTS.md, 2026-12-22)
            let j = |q: usize| *js.get_unchecked(k + q) as usize;
            let (j0, j1, j2, j3) = (j(0), j(1), j(2), j(3));
            let two =
                |p: *const f64, a: usize, b: usize| _mm_loadh_pd(_mm_load_sd(p.add(a)), p.add(b));
            let xj = _mm256_set_m128d(two(px, j2, j3), two(px, j0, j1));
            let yj = _mm256_set_m128d(two(py, j2, j3), two(py, j0, j1));
            let dx = img(_mm256_sub_pd(xi, xj), lx, hx, nhx);
            let dy = _mm256_sub_pd(yi, yj);
            let dy = if self.periodic_y {
                img(dy, ly, hy, nhy)
            } else {
                dy
            };
            let r2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
            let ok = _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_LT_OQ>(r2, r2max),
                _mm256_cmp_pd::<_CMP_GT_OQ>(r2, zero),
            );
            let bits = _mm256_movemask_pd(ok) as usize;
            // compress the accepted lanes to the front, in lane order, and append all four
            // (the batch has room: it is flushed while fewer than LANES slots are left)
            let perm64 = _mm256_loadu_si256(COMPRESS64[bits].as_ptr() as *const __m256i);
            let l = b.p.n;
            // SAFETY: l + LANES <= BATCH (flush below keeps it so); the stores stay in the arrays.
            let st = |dst: *mut f64, v: __m256d| {
                let v = _mm256_castsi256_pd(_mm256_permutevar8x32_epi32(
                    _mm256_castpd_si256(v),
                    perm64,
                ));
                _mm256_storeu_pd(dst, v);
            };
            st(b.p.dx.as_mut_ptr().add(l), dx);
            st(b.p.dy.as_mut_ptr().add(l), dy);
            if double {
                st(b.p.r2.as_mut_ptr().add(l), r2);
            }
            let jc = compress32(jv, bits);
            _mm_storeu_si128(b.j.as_mut_ptr().add(l) as *mut __m128i, jc);
            _mm_storeu_si128(b.i.as_mut_ptr().add(l) as *mut __m128i, iv);
            b.p.n = l + bits.count_ones() as usize;
            if b.p.n > BATCH - LANES {
                self.flush::<T>(b, out, virial);
            }
            // SAFETY: g / 64 < last.len() (asserted above).
            i += (*last.get_unchecked(g / 64) >> (g % 64)) as usize & 1;
        }
    }
}

/// The flush's scatter of the batch's first `n` pairs, in lane order: Σ r·F^C, then slot i +
/// (fx, fy, τ, 0) and slot j + (−fx, −fy, τ, 0) (`Slot::add_reaction`). Without the
/// transverse force the torque lane gets + 0.0, which leaves its +0.0.
///
/// # Safety
/// Every index of the first `n` lanes names a slot of `out` that no other running task
/// touches.
#[inline(always)]
unsafe fn scatter<const T: bool>(b: &Batch, n: usize, out: &ForcePtrs, virial: &mut f64) {
    let f = &b.out;
    for l in 0..n {
        let (i, j) = (b.i[l] as usize, b.j[l] as usize);
        *virial += f.vir[l];
        let v = [f.fx[l], f.fy[l], if T { f.tq[l] } else { 0.0 }];
        (*out.f.at(i)).add(v);
        (*out.f.at(j)).add_reaction(v);
    }
}

/// The flush's scatter with AVX2, lane by lane in batch order as the scalar loop: Σ r·F^C,
/// then slot i + (fx, fy, τ, 0) and slot j + (−fx, −fy, τ, 0). The reaction is the pair's
/// vector with the signs of its first two lanes flipped by an exclusive or, where the scalar
/// `add_reaction` subtracts: IEEE 754 defines a − b as a + (−b), so the bits are the same
/// (`the_avx2_scatter_is_the_scalar_one`), for two vector operations fewer a pair (a
/// subtraction and a blend; bench/RESULTS.md, 2026-12-24, eighth session). The mask passes
/// through `black_box`: seen as a constant, the compiler turns the addition of the negation
/// back into that subtraction and blend.
///
/// # Safety
/// The CPU has AVX2; every index of the batch's first `n` lanes names a slot of `out` that no
/// other running task touches (as in the flush).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn scatter_avx2<const T: bool>(b: &Batch, n: usize, out: &ForcePtrs, virial: &mut f64) {
    use std::arch::x86_64::*;
    const SIGN: i64 = i64::MIN;
    let m = std::hint::black_box(SIGN);
    let flip = _mm256_castsi256_pd(_mm256_set_epi64x(0, 0, m, m));
    let f = &b.out;
    assert!(n <= BATCH);
    for l in 0..n {
        let (i, j) = (
            *b.i.get_unchecked(l) as usize,
            *b.j.get_unchecked(l) as usize,
        );
        *virial += *f.vir.get_unchecked(l);
        let tq = if T { *f.tq.get_unchecked(l) } else { 0.0 };
        let v = _mm256_set_pd(0.0, tq, *f.fy.get_unchecked(l), *f.fx.get_unchecked(l));
        let (si, sj) = (out.f.at(i) as *mut f64, out.f.at(j) as *mut f64);
        _mm256_store_pd(si, _mm256_add_pd(_mm256_load_pd(si), v));
        _mm256_store_pd(
            sj,
            _mm256_add_pd(_mm256_load_pd(sj), _mm256_xor_pd(v, flip)),
        );
    }
}

impl PairCtx<'_> {
    /// The flush's preparation of the whole groups of four lanes below `n`: the identifiers
    /// (min, max), the kind pairs, ṽ_i − ṽ_j and ½ (ω̃_i + ω̃_j), the scalar flush's operations,
    /// on the records loaded one per register and transposed, the identifiers and kinds taken
    /// from the records' tags (`work::tag`). Returns where the scalar preparation takes over.
    ///
    /// # Safety
    /// The CPU has AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn prepare_avx2(&self, b: &mut Batch, n: usize) -> usize {
        use std::arch::x86_64::*;
        let w = self.w;
        let len = self.id.len();
        assert!(w.v.len() >= len);
        let pv = w.v.as_ptr();
        let nk = self.nk;
        // SAFETY: the batch holds indices of this state only (below len); records are aligned
        // to 32 bytes.
        let rec = |k: usize| _mm256_load_pd(pv.add(k) as *const f64);
        // the tags of four records: [t0 t1 t2 t3], then their 32-bit halves split into the
        // identifiers (low halves) and the exponent-and-kind words (high halves)
        let split = _mm256_setr_epi32(0, 2, 4, 6, 1, 3, 5, 7);
        let tags = |r: &[__m256d; 4]| {
            let (a, c) = (
                _mm256_unpackhi_pd(r[0], r[1]),
                _mm256_unpackhi_pd(r[2], r[3]),
            );
            let t = _mm256_castpd_si256(_mm256_permute2f128_pd::<0x31>(a, c));
            _mm256_permutevar8x32_epi32(t, split)
        };
        let kind_bits = _mm_set1_epi32(0xFF);
        let half = _mm256_set1_pd(0.5);
        let mut l = 0;
        while l + LANES <= n {
            let i: [usize; 4] = core::array::from_fn(|q| b.i[l + q] as usize);
            let j: [usize; 4] = core::array::from_fn(|q| b.j[l + q] as usize);
            debug_assert!(i.iter().chain(&j).all(|&k| k < len));
            // per pair q, the records' difference (ṽx, ṽy of i − j) and sum (ω̃ of i + j),
            // then transposed into four pairs per register: the same subtractions and
            // additions, lane by lane, as the scalar code (the tag lanes' are discarded)
            let (ri, rj): ([__m256d; 4], [__m256d; 4]) = (
                core::array::from_fn(|q| rec(i[q])),
                core::array::from_fn(|q| rec(j[q])),
            );
            let d: [__m256d; 4] = core::array::from_fn(|q| _mm256_sub_pd(ri[q], rj[q]));
            let s: [__m256d; 4] = core::array::from_fn(|q| _mm256_add_pd(ri[q], rj[q]));
            // [d0.x d1.x d0.w d1.w], [d0.y d1.y ..], likewise for pairs 2 and 3
            let (t0, t1) = (
                _mm256_unpacklo_pd(d[0], d[1]),
                _mm256_unpackhi_pd(d[0], d[1]),
            );
            let (t2, t3) = (
                _mm256_unpacklo_pd(d[2], d[3]),
                _mm256_unpackhi_pd(d[2], d[3]),
            );
            let dvx = _mm256_permute2f128_pd::<0x20>(t0, t2);
            let dvy = _mm256_permute2f128_pd::<0x20>(t1, t3);
            // [s0.x s1.x s0.spin s1.spin], [s2.x s3.x s2.spin s3.spin]: the upper halves
            let (u0, u2) = (
                _mm256_unpacklo_pd(s[0], s[1]),
                _mm256_unpacklo_pd(s[2], s[3]),
            );
            let wbar = _mm256_mul_pd(half, _mm256_permute2f128_pd::<0x31>(u0, u2));
            // SAFETY: l + LANES <= n <= BATCH.
            _mm256_storeu_pd(b.p.dvx.as_mut_ptr().add(l), dvx);
            _mm256_storeu_pd(b.p.dvy.as_mut_ptr().add(l), dvy);
            _mm256_storeu_pd(b.p.wbar.as_mut_ptr().add(l), wbar);
            let (ti, tj) = (tags(&ri), tags(&rj));
            let (a, c) = (_mm256_castsi256_si128(ti), _mm256_castsi256_si128(tj));
            _mm_storeu_si128(
                b.p.id_lo.as_mut_ptr().add(l) as *mut __m128i,
                _mm_min_epu32(a, c),
            );
            _mm_storeu_si128(
                b.p.id_hi.as_mut_ptr().add(l) as *mut __m128i,
                _mm_max_epu32(a, c),
            );
            let kp = b.p.kp.as_mut_ptr().add(l) as *mut __m128i;
            if nk == 1 {
                // one kind: every kind pair is 0
                _mm_storeu_si128(kp, _mm_setzero_si128());
            } else {
                // ki nk + kj in 32-bit lanes (exact: nk² entries fit easily)
                let kinds = |t: __m256i| _mm_and_si128(_mm256_extracti128_si256::<1>(t), kind_bits);
                let ki = _mm_mullo_epi32(kinds(ti), _mm_set1_epi32(nk as i32));
                _mm_storeu_si128(kp, _mm_add_epi32(ki, kinds(tj)));
            }
            l += LANES;
        }
        l
    }

    /// `strip` with the AVX-512 scan, the whole loop compiled for AVX-512F (the scan inlined).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn strip_avx512<const T: bool>(
        &self,
        b: &mut Batch,
        l: &StripList,
        out: &ForcePtrs,
    ) -> f64 {
        let mut virial = 0.0;
        self.scan_avx512::<T>(b, out, &mut virial, l);
        self.flush::<T>(b, out, &mut virial);
        virial
    }

    /// `scan_avx2` two groups at a time: eight entries in one 512-bit register, the low four
    /// lanes of group g (particle i), the high four of group g + 1 (i, or the next particle
    /// where g was i's last group). The j side's positions come by loads into register halves
    /// as in `scan_avx2`: with gathers, a whole step took 1.5 times as long on a Zen 5 machine
    /// (bench/RESULTS.md, 2026-12-24). The same dx, dy, r² and acceptance per lane as the
    /// scalar loop; the accepted lanes are compressed in lane order, so the batch holds exactly
    /// the scalar path's pairs in list order (its flushes fall elsewhere, which changes no
    /// sum: every force slot still receives its terms in list order).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn scan_avx512<const T: bool>(
        &self,
        b: &mut Batch,
        out: &ForcePtrs,
        virial: &mut f64,
        list: &StripList,
    ) {
        use std::arch::x86_64::*;
        const L: usize = 2 * LANES;
        let (lx, hx) = (_mm512_set1_pd(self.lx), _mm512_set1_pd(0.5 * self.lx));
        let (nhx, ly) = (_mm512_set1_pd(-0.5 * self.lx), _mm512_set1_pd(self.ly));
        let (hy, nhy) = (
            _mm512_set1_pd(0.5 * self.ly),
            _mm512_set1_pd(-0.5 * self.ly),
        );
        let r2max = _mm512_set1_pd(self.r2_max);
        let zero = _mm512_setzero_pd();
        // r² goes to the batch for the double kernel only (the mixed one recomputes it in f32)
        let double = self.precision == PairPrecision::Double;
        let (px, py) = (self.x.as_ptr(), self.y.as_ptr());
        // the scalar `image`: d − l where d > h, d + l where d < −h (exclusive), else d
        let img = |d: __m512d, l: __m512d, h: __m512d, nh: __m512d| {
            let hi = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(d, h);
            let lo = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(d, nh);
            let r = _mm512_mask_add_pd(d, lo, d, l);
            _mm512_mask_sub_pd(r, hi, d, l)
        };
        let (js, last) = (&list.j[..], &list.last[..]);
        let groups = (js.len() - PAD) / LANES;
        assert!(last.len() * 64 >= groups && list.i1 <= self.x.len() && list.i1 <= self.y.len());
        const { assert!(PAD >= LANES) };
        let mut i = list.i0;
        let mut g = 0;
        while g < groups {
            debug_assert!(i < list.i1);
            let k = LANES * g;
            // SAFETY: g is even, so groups g and g + 1 share a word of `last`, g / 64 <
            // last.len() (asserted above).
            let ends = (*last.get_unchecked(g / 64) >> (g % 64)) as usize & 3;
            // the second group exists unless g is the strip's last; if not, its lanes (PAD
            // entries past the groups, PAD >= LANES: the last particle, which is i) are
            // masked off and its i is i (i + 1 may lie past the arrays)
            let both = g + 1 < groups;
            let i2 = if both { i + (ends & 1) } else { i };
            // SAFETY: i, i2 < i1 (every particle of the strip has at least one group and i
            // moves on only after its last one); k + L <= the list's length (PAD >= LANES);
            // every entry is an index below the arrays' length (the list is built from this
            // state's slots).
            let pair = |p: *const f64| {
                _mm512_insertf64x4::<1>(_mm512_set1_pd(*p.add(i)), _mm256_set1_pd(*p.add(i2)))
            };
            let (xi, yi) = (pair(px), pair(py));
            let iv = _mm256_set_m128i(_mm_set1_epi32(i2 as i32), _mm_set1_epi32(i as i32));
            let jv = _mm256_loadu_si256(js.as_ptr().add(k) as *const __m256i);
            let j = |q: usize| *js.get_unchecked(k + q) as usize;
            let two =
                |p: *const f64, a: usize, b: usize| _mm_loadh_pd(_mm_load_sd(p.add(a)), p.add(b));
            let eight = |p: *const f64| {
                let lo = _mm256_set_m128d(two(p, j(2), j(3)), two(p, j(0), j(1)));
                let hi = _mm256_set_m128d(two(p, j(6), j(7)), two(p, j(4), j(5)));
                _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(lo), hi)
            };
            let (xj, yj) = (eight(px), eight(py));
            let dx = img(_mm512_sub_pd(xi, xj), lx, hx, nhx);
            let dy = _mm512_sub_pd(yi, yj);
            let dy = if self.periodic_y {
                img(dy, ly, hy, nhy)
            } else {
                dy
            };
            let r2 = _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy));
            let tail: __mmask8 = if both { 0xFF } else { 0x0F };
            let ok = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(r2, r2max)
                & _mm512_cmp_pd_mask::<_CMP_GT_OQ>(r2, zero)
                & tail;
            let l = b.p.n;
            // SAFETY: l + L <= BATCH (the flush below keeps it so); the stores stay in the
            // arrays. The compresses are register to register (a compress to memory is slow
            // on AMD's cores) and each store writes all eight lanes, the accepted ones first.
            let st = |dst: *mut f64, v: __m512d| {
                _mm512_storeu_pd(dst, _mm512_maskz_compress_pd(ok, v));
            };
            let st32 = |dst: *mut u32, v: __m256i| {
                let c = _mm512_maskz_compress_epi32(ok as __mmask16, _mm512_zextsi256_si512(v));
                _mm256_storeu_si256(dst as *mut __m256i, _mm512_castsi512_si256(c));
            };
            st(b.p.dx.as_mut_ptr().add(l), dx);
            st(b.p.dy.as_mut_ptr().add(l), dy);
            if double {
                st(b.p.r2.as_mut_ptr().add(l), r2);
            }
            st32(b.j.as_mut_ptr().add(l), jv);
            st32(b.i.as_mut_ptr().add(l), iv);
            b.p.n = l + ok.count_ones() as usize;
            if b.p.n > BATCH - L {
                self.flush::<T>(b, out, virial);
            }
            i = i2 + (ends >> 1);
            g += 2;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `near` lists the same candidates in the same order one at a time, four at a time and
    /// eight at a time (masked), for every cell size up to 40 and every start, on the ways the
    /// CPU has; candidates near the cutoff included.
    #[test]
    fn near_lists_the_same_on_every_way() {
        let mut rnd = crate::testing::uniform(11);
        let n = 64;
        let x: Vec<f64> = (0..n).map(|_| 2.0 * rnd()).collect();
        let y: Vec<f64> = (0..n).map(|_| 2.0 * rnd()).collect();
        let mut ways = vec![Near::Scalar];
        if pairs::best_simd_path() >= pairs::SimdPath::Avx2 {
            ways.push(Near::Avx2);
        }
        if pairs::best_simd_path() >= pairs::SimdPath::Avx512 {
            ways.push(Near::Avx512);
        }
        let mut checked = 0;
        for t0 in 0..24 {
            for t1 in t0..(t0 + 40).min(n) {
                let (xi, yi) = (x[t0], y[t0] + 0.01);
                // a cutoff through the candidates: some in, some out, one at r² = r2 exactly
                let m = (t0 + t1) / 2;
                let r2 = (xi - x[m]).powi(2) + (yi - y[m]).powi(2);
                let lists: Vec<Vec<u32>> = ways
                    .iter()
                    .map(|&w| {
                        // the caller's reserve (`list_strip_with`): the vector ways' stores
                        let mut j = Vec::with_capacity(1 + t1 - t0 + 2 * LANES);
                        j.push(7u32);
                        let q = Probe {
                            xi,
                            yi,
                            pos: Pos { x: &x, y: &y },
                            r2,
                        };
                        near(&mut j, q, t0, t1, w);
                        j
                    })
                    .collect();
                for l in &lists[1..] {
                    assert_eq!(l, &lists[0], "cell {t0}..{t1}");
                }
                checked += lists[0].len();
            }
        }
        assert!(checked > 1000, "{checked} listed");
        eprintln!("{} ways, {checked} entries", ways.len());
    }

    /// The candidates of particle i of cell (cx, cy) the plain way: its own cell from i + 1,
    /// then the four stencil cells one by one (module docs), one at a time.
    fn reference_candidates(list: &VerletList, x: &[f64], y: &[f64], i: usize) -> Vec<u32> {
        let g = list.cells.grid;
        let cs = &list.cells.cell_start;
        let d = list.domain;
        let c = cs.partition_point(|&s| s as usize <= i) - 1;
        let (cx, cy) = (c / g.ncy, c % g.ncy);
        let (cxn, sxn) = if cx + 1 == g.ncx {
            (0, d.lx)
        } else {
            (cx + 1, 0.0)
        };
        let up = match (cy + 1 < g.ncy, d.periodic_y) {
            (true, _) => Some((cy + 1, 0.0)),
            (false, true) => Some((0, d.ly)),
            _ => None,
        };
        let down = match (cy > 0, d.periodic_y) {
            (true, _) => Some((cy - 1, 0.0)),
            (false, true) => Some((g.ncy - 1, -d.ly)),
            _ => None,
        };
        let cells = [
            up.map(|(y, sy)| (cx, y, 0.0, sy)),
            down.map(|(y, sy)| (cxn, y, sxn, sy)),
            Some((cxn, cy, sxn, 0.0)),
            up.map(|(y, sy)| (cxn, y, sxn, sy)),
        ];
        let r2 = list.r_list * list.r_list;
        let mut j = Vec::new();
        let at = |sx: f64, sy: f64| Probe {
            xi: x[i] - sx,
            yi: y[i] - sy,
            pos: Pos { x, y },
            r2,
        };
        near(
            &mut j,
            at(0.0, 0.0),
            i + 1,
            cs[c + 1] as usize,
            Near::Scalar,
        );
        for (ncx, ncy, sx, sy) in cells.into_iter().flatten() {
            let n = ncx * g.ncy + ncy;
            near(
                &mut j,
                at(sx, sy),
                cs[n] as usize,
                cs[n + 1] as usize,
                Near::Scalar,
            );
        }
        j
    }

    /// The rebuild, which joins neighbouring cells into runs and tests them with the CPU's
    /// vector way, lists each particle's candidates as the plain five-cell walk does, in the
    /// same order: periodic and walled boxes, boxes of three cells a side, sparse boxes, and
    /// one whose empty cells bring runs of different periodic shifts next to each other.
    #[test]
    fn the_joined_runs_list_what_the_five_cells_do() {
        let mut checked = 0;
        // (lx, ly, periodic in y, positions)
        type Box2 = (f64, f64, bool, Vec<(f64, f64)>);
        let mut boxes: Vec<Box2> = Vec::new();
        for (lx, ly, periodic_y, n) in [
            (24.0, 12.0, true, 864),
            (24.0, 12.0, false, 864),
            (4.0, 4.0, true, 48),
            (4.5, 3.9, false, 30),
            (30.0, 9.0, true, 60),
            (30.0, 9.0, true, 12),
        ] {
            let mut rnd = crate::testing::uniform(5 + n as u64);
            let p = (0..n).map(|_| (lx * rnd(), ly * rnd())).collect();
            boxes.push((lx, ly, periodic_y, p));
        }
        // three cells a side, (0, 2), (1, 0) and (1, 1) empty: the run of cell (0, 0) and its
        // upper neighbour ends where cell (1, 2), seen through the shift −ly, begins, and the
        // particle at (1.4, 3.95) is a neighbour of the one at (1.3, 0.05) only through it
        boxes.push((
            4.0,
            4.0,
            true,
            vec![(1.3, 0.05), (0.5, 2.0), (1.4, 3.95), (3.0, 2.0)],
        ));
        for (lx, ly, periodic_y, p) in boxes {
            let model = Model::paper_fluid(lx, ly, periodic_y, Vec::new());
            let st = at_rest(p.iter().copied());
            for simd in [false, true] {
                let pool = Pool::new(1).unwrap();
                let mut list = VerletList::new(&model);
                let mut s = st.clone();
                let mut order = vec![0; s.len()];
                let mut scratch = vec![0.0; s.len()];
                list.rebuild(&pool, 1, &mut s, false, simd, &mut scratch, &mut order);
                for l in list.strips.iter().filter(|l| l.i1 > l.i0) {
                    let mut g = 0;
                    for i in l.i0..l.i1 {
                        let want = reference_candidates(&list, &s.x, &s.y, i);
                        // i's groups: up to and including its marked last one
                        let mut got = Vec::new();
                        loop {
                            got.extend_from_slice(&l.j[LANES * g..LANES * (g + 1)]);
                            g += 1;
                            if l.last[(g - 1) / 64] >> ((g - 1) % 64) & 1 == 1 {
                                break;
                            }
                        }
                        while got.last() == Some(&(i as u32)) {
                            got.pop();
                        }
                        assert_eq!(got, want, "{lx} x {ly} periodic {periodic_y}, i = {i}");
                        checked += want.len();
                    }
                }
            }
        }
        assert!(checked > 10_000, "{checked} listed");
    }

    /// The AVX-512 passes of the rebuild test give the scalar passes' largest |d − s|² and
    /// range, bit for bit up to zero signs, with displacements across both periodic seams and
    /// chunk lengths that leave a scalar tail.
    #[test]
    fn the_vector_rebuild_test_is_the_scalar_one() {
        if pairs::best_simd_path() < pairs::SimdPath::Avx512 {
            eprintln!("no AVX-512 on this CPU: nothing to compare");
            return;
        }
        for periodic_y in [false, true] {
            let model = Model::paper_fluid(30.0, 12.0, periodic_y, Vec::new());
            let d = Domain::of(&model);
            let mut rnd = crate::testing::uniform(17);
            let mut st = State::default();
            for k in 0..1000 {
                let (xr, yr) = (30.0 * rnd(), 12.0 * rnd());
                // steps of up to 0.4, wrapped into the box as the drift does
                let (x, y) = (xr + 0.8 * (rnd() - 0.5), yr + 0.8 * (rnd() - 0.5));
                st.x_ref.push(xr);
                st.y_ref.push(yr);
                st.x.push(x.rem_euclid(30.0));
                st.y.push(if periodic_y { y.rem_euclid(12.0) } else { y });
                st.id.push(k);
            }
            let (hx, hy) = (0.5 * d.lx, 0.5 * d.ly);
            let mut wrapped = 0;
            for (a, b) in [(0, 1000), (3, 3), (5, 12), (8, 16), (1, 998)] {
                let (mut m, mut r) = (
                    0.0f64,
                    [
                        f64::INFINITY,
                        f64::NEG_INFINITY,
                        f64::INFINITY,
                        f64::NEG_INFINITY,
                    ],
                );
                for i in a..b {
                    let raw = st.x[i] - st.x_ref[i];
                    let dx = image(raw, d.lx, hx);
                    wrapped += (dx != raw) as usize;
                    let dy = st.y[i] - st.y_ref[i];
                    let dy = if periodic_y { image(dy, d.ly, hy) } else { dy };
                    m = m.max(dx * dx + dy * dy);
                    r = [r[0].min(dx), r[1].max(dx), r[2].min(dy), r[3].max(dy)];
                }
                // SAFETY: the CPU has AVX-512F (checked above).
                let (mv, rv, done) = unsafe { pass_avx512(Pos4::of(&st, a..b), d, [0.0; 2]) };
                let done = a + done;
                let (mut mv, mut rv) = (mv, rv);
                for i in done..b {
                    let dx = image(st.x[i] - st.x_ref[i], d.lx, hx);
                    let dy = st.y[i] - st.y_ref[i];
                    let dy = if periodic_y { image(dy, d.ly, hy) } else { dy };
                    mv = mv.max(dx * dx + dy * dy);
                    rv = [rv[0].min(dx), rv[1].max(dx), rv[2].min(dy), rv[3].max(dy)];
                }
                assert_eq!(mv, m, "{a}..{b}, periodic y {periodic_y}");
                assert_eq!(rv, r, "{a}..{b}, periodic y {periodic_y}");
                assert!(done <= b && (b - done) < 8 && (done - a) % 8 == 0);
                // Reach::of, vector and scalar, is the same
                for vector in [false, true] {
                    let q = Reach::of(Pos4::of(&st, a..b), d, vector);
                    assert_eq!((q.m, q.r), (m, r), "Reach::of, vector {vector}");
                }
                // the second pass: from the middle of the range
                let s = [0.5 * (r[0] + r[1]), 0.5 * (r[2] + r[3])];
                let from_middle = |i: usize| {
                    let dx = image(st.x[i] - st.x_ref[i], d.lx, hx) - s[0];
                    let dy = st.y[i] - st.y_ref[i];
                    let dy = if periodic_y { image(dy, d.ly, hy) } else { dy } - s[1];
                    dx * dx + dy * dy
                };
                let m2 = (a..b).map(from_middle).fold(0.0, f64::max);
                // SAFETY: as above.
                let (mv2, _, done) = unsafe { pass_avx512(Pos4::of(&st, a..b), d, s) };
                let mv2 = (a + done..b).map(from_middle).fold(mv2, f64::max);
                assert_eq!(mv2, m2, "second pass, {a}..{b}, periodic y {periodic_y}");
            }
            assert!(
                wrapped > 10,
                "some displacements cross the x seam: {wrapped}"
            );
        }
    }

    /// Particles of kind 0 at rest at `positions`, identifiers in order.
    fn at_rest(positions: impl Iterator<Item = (f64, f64)>) -> State {
        crate::testing::particles(positions, || [0.0; 3])
    }

    /// The rebuild decision with the drift's first pass (`needs_rebuild_from`, which also skips
    /// the second pass where the range's corners cannot fail it) is the rule's, computed here
    /// from scratch: for displacements that fill a box of half-width a around an offset
    /// (corners included, some across the x seam) and for a sheared fluid, with a swept across
    /// the threshold on both sides, in periodic and walled boxes; with the first pass joined
    /// from uneven pieces, and on the scalar and the vector pass. Both outcomes occur, and
    /// some decisions are taken by the corner bound alone.
    #[test]
    fn the_rebuild_decision_from_the_drifts_first_pass_is_the_rules() {
        for periodic_y in [true, false] {
            let model = Model::paper_fluid(24.0, 12.0, periodic_y, Vec::new());
            let d = Domain::of(&model);
            let mut rnd = crate::testing::uniform(41);
            let mut st = at_rest((0..864).map(|_| (24.0 * rnd(), 0.5 + 11.0 * rnd())));
            let pool = Pool::new(2).unwrap();
            let mut list = VerletList::new(&model);
            let (mut order, mut scratch) = (vec![0; st.len()], vec![0.0; st.len()]);
            list.rebuild(&pool, 2, &mut st, false, true, &mut scratch, &mut order);
            let (x0, y0) = (st.x.clone(), st.y.clone());
            let thr = list.rebuild_disp2;
            let half = thr.sqrt();
            let n = st.len();
            let (mut yes, mut no, mut by_corners) = (0, 0, 0);
            for pattern in 0..2 {
                for step in 0..60 {
                    // the corner distance of the box from 0.9 to 1.1 times the threshold's
                    let a = half / 2f64.sqrt() * (0.9 + 0.2 * step as f64 / 59.0);
                    let off = (0.37 * a, -0.21 * a);
                    for k in 0..n {
                        let (u, w) = match (pattern, k % 7) {
                            // the corners themselves
                            (0, 0) => (
                                if k % 2 == 0 { 1.0 } else { -1.0 },
                                if k % 4 < 2 { 1.0 } else { -1.0 },
                            ),
                            (0, _) => (2.0 * rnd() - 1.0, 2.0 * rnd() - 1.0),
                            // a shear along x by y, thermal along y
                            _ => (y0[k] / 6.0 - 1.0, 0.1 * (2.0 * rnd() - 1.0)),
                        };
                        st.x[k] = (x0[k] + off.0 + a * u).rem_euclid(24.0);
                        st.y[k] = y0[k] + off.1 + a * w;
                    }
                    // the rule from scratch
                    let disp: Vec<(f64, f64)> =
                        (0..n).map(|k| Pos4::of(&st, 0..n).disp(k, d)).collect();
                    let m = disp.iter().map(|(x, y)| x * x + y * y).fold(0.0, f64::max);
                    let want = m > thr && {
                        let lo = |f: fn(&(f64, f64)) -> f64| {
                            disp.iter().map(f).fold(f64::INFINITY, f64::min)
                        };
                        let hi = |f: fn(&(f64, f64)) -> f64| {
                            disp.iter().map(f).fold(f64::NEG_INFINITY, f64::max)
                        };
                        let mx = 0.5 * (lo(|p| p.0) + hi(|p| p.0));
                        let my = 0.5 * (lo(|p| p.1) + hi(|p| p.1));
                        disp.iter()
                            .map(|(x, y)| (x - mx) * (x - mx) + (y - my) * (y - my))
                            .fold(0.0, f64::max)
                            > thr
                    };
                    assert_eq!(list.needs_rebuild(&pool, &st, d), want, "a {a}");
                    for vector in [false, true] {
                        if vector && pairs::best_simd_path() < pairs::SimdPath::Avx512 {
                            continue;
                        }
                        // the first pass in uneven pieces, as the drift leaves it
                        let cut = [0, 5, 13, 300, 301, n];
                        let reach = cut
                            .windows(2)
                            .map(|w| Reach::of(Pos4::of(&st, w[0]..w[1]), d, vector))
                            .fold(Reach::NONE, Reach::join);
                        assert_eq!(list.needs_rebuild_from(&pool, &st, d, reach), want, "a {a}");
                    }
                    let r = Reach::of(Pos4::of(&st, 0..n), d, false).r;
                    let (mx, my) = (0.5 * (r[0] + r[1]), 0.5 * (r[2] + r[3]));
                    let (ax, ay) = ((r[1] - mx).max(mx - r[0]), (r[3] - my).max(my - r[2]));
                    by_corners += (m > thr && ax * ax + ay * ay <= thr) as usize;
                    if want {
                        yes += 1;
                    } else {
                        no += 1;
                    }
                }
            }
            assert!(yes > 10 && no > 10, "{yes} rebuilds, {no} not");
            assert!(by_corners > 5, "{by_corners} decisions by the corner bound");
        }
    }

    /// The AVX2 scatter adds to every slot what the scalar one adds, bit for bit, with and
    /// without the torque: runs of one i as the list makes them, j anywhere (some twice in a
    /// row), forces of both signs with zeros of both signs, subnormals and large values.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx2_scatter_is_the_scalar_one() {
        use crate::neighbors::work::Slot;
        if !pairs::have_avx2() {
            eprintln!("no AVX2 on this CPU: the AVX2 scatter cannot run here");
            return;
        }
        let mut seed = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let special = [0.0, -0.0, 1e-310, -1e-310, 3.5e300, -2.5e-300];
        let value = |r: u64| {
            if r % 7 == 0 {
                special[(r >> 8) as usize % special.len()]
            } else {
                ((r >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 100.0
            }
        };
        let slots = 300;
        let mut b = Batch::new();
        let n = BATCH - 3;
        for l in 0..n {
            b.i[l] = (l / 5) as u32;
            b.j[l] = if l % 9 == 4 {
                b.j[l - 1]
            } else {
                (next() % slots as u64) as u32
            };
            b.out.fx[l] = value(next());
            b.out.fy[l] = value(next());
            b.out.tq[l] = value(next());
            b.out.vir[l] = value(next());
        }
        let start: Vec<Slot> = (0..slots)
            .map(|_| Slot([value(next()), value(next()), value(next()), 0.0]))
            .collect();
        let run = |avx: bool, torque: bool| {
            let mut f = start.clone();
            let out = ForcePtrs {
                f: crate::parallel::SyncPtr(f.as_mut_ptr()),
            };
            let mut virial = 0.25;
            // SAFETY: every index is below `slots`; one thread; the CPU has AVX2.
            unsafe {
                match (avx, torque) {
                    (false, false) => scatter::<false>(&b, n, &out, &mut virial),
                    (false, true) => scatter::<true>(&b, n, &out, &mut virial),
                    (true, false) => scatter_avx2::<false>(&b, n, &out, &mut virial),
                    (true, true) => scatter_avx2::<true>(&b, n, &out, &mut virial),
                }
            }
            let bits: Vec<[u64; 4]> = f.iter().map(|s| s.0.map(f64::to_bits)).collect();
            (bits, virial.to_bits())
        };
        for torque in [false, true] {
            let scalar = run(false, torque);
            assert_eq!(run(true, torque), scalar, "torque {torque}");
            // the scatter did add something to most slots
            let moved = scalar
                .0
                .iter()
                .zip(&start)
                .filter(|(a, s)| **a != s.0.map(f64::to_bits));
            assert!(moved.count() > slots / 2);
        }
    }

    /// The AVX2 preparation fills a batch as the scalar loop does, bit for bit, the identifiers
    /// and kinds taken from the records' tags: identifiers across the whole u32 range (0, 2³¹,
    /// u32::MAX and their neighbours), one kind and three, records the predictor wrote. It
    /// fails if a tag's identifier or kind is read from the wrong half or lane.
    #[test]
    fn the_avx2_preparation_is_the_scalar_one() {
        if !pairs::have_avx2() {
            return;
        }
        let model = Model::paper_fluid(10.0, 10.0, true, Vec::new());
        let mut rnd = crate::testing::uniform(23);
        let n = 500;
        let mut st = at_rest((0..n).map(|_| (10.0 * rnd(), 10.0 * rnd())));
        let special = [0, 1, 2, 1 << 31, (1 << 31) - 1, u32::MAX - 1, u32::MAX];
        for k in 0..n {
            st.id[k] = special.get(k).copied().unwrap_or((rnd() * 4.2e9) as u32);
            for a in [&mut st.vx, &mut st.vy, &mut st.spin, &mut st.fx, &mut st.fy] {
                a[k] = rnd() - 0.5;
            }
            st.torque[k] = rnd() - 0.5;
        }
        let pool = Pool::new(1).unwrap();
        let pairs_of = |b: &mut Batch, rnd: &mut dyn FnMut() -> f64| {
            for l in 0..BATCH {
                b.i[l] = ((l / 5) % n) as u32;
                b.j[l] = (rnd() * n as f64) as u32 % n as u32;
            }
        };
        for nk in [1usize, 3] {
            for k in 0..n {
                st.kind[k] = (k % nk) as u8;
            }
            let mut w = Work::default();
            crate::integrate::predict::predict(&pool, &st, &model, 0.0065, &mut w);
            let mut b0 = Batch::new();
            pairs_of(&mut b0, &mut rnd);
            let prepared = |simd: bool| {
                let ctx = PairCtx {
                    x: &st.x,
                    y: &st.y,
                    id: &st.id,
                    kind: &st.kind,
                    w: &w,
                    lx: 10.0,
                    ly: 10.0,
                    periodic_y: true,
                    params: &[],
                    nk,
                    r2_max: 1.0,
                    seed: 1,
                    step: 0,
                    noise: Noise::Uniform,
                    precision: PairPrecision::Mixed,
                    simd,
                    avx512: false,
                };
                let mut b = Batch::new();
                b.i = b0.i;
                b.j = b0.j;
                // an uneven count: the scalar loop takes the last lanes on both ways
                ctx.prepare(&mut b, BATCH - 3);
                let p = &b.p;
                let bits = |a: &[f64; BATCH]| a.map(f64::to_bits);
                (
                    (p.id_lo, p.id_hi, p.kp),
                    (bits(&p.dvx), bits(&p.dvy), bits(&p.wbar)),
                )
            };
            let scalar = prepared(false);
            assert_eq!(prepared(true), scalar, "{nk} kinds");
            // the lanes hold the pairs' values, not zeros
            let (ids, kinds) = (scalar.0 .1, scalar.0 .2);
            assert!(ids[..BATCH - 3].iter().filter(|&&h| h > 1 << 31).count() > BATCH / 4);
            assert_eq!(kinds[..BATCH - 3].iter().any(|&k| k > 0), nk > 1);
        }
    }

    /// Every strip's list: whole groups of four, each particle's last group marked, and the
    /// `PAD` tail entries the strip's last particle, so that the lanes the AVX-512 scan reads
    /// past an odd count of groups are self-pairs (r² = 0, rejected even unmasked).
    #[test]
    fn the_padding_is_the_last_particle() {
        let model = Model::paper_fluid(24.0, 12.0, true, Vec::new());
        let mut rnd = crate::testing::uniform(3);
        let mut st = at_rest((0..864).map(|_| (24.0 * rnd(), 12.0 * rnd())));
        let pool = Pool::new(1).unwrap();
        let mut list = VerletList::new(&model);
        let mut order = vec![0; st.len()];
        let mut scratch = vec![0.0; st.len()];
        list.rebuild(&pool, 1, &mut st, false, true, &mut scratch, &mut order);
        let (mut odd, mut strips) = (0, 0);
        for s in list.strips.iter().filter(|s| s.i1 > s.i0) {
            strips += 1;
            let body = s.j.len() - PAD;
            assert_eq!(body % LANES, 0);
            let groups = body / LANES;
            odd += groups % 2;
            let marked: u32 = s.last.iter().map(|w| w.count_ones()).sum();
            assert_eq!(marked as usize, s.i1 - s.i0, "one last group per particle");
            assert!(s.last[(groups - 1) / 64] >> ((groups - 1) % 64) & 1 == 1);
            assert!(
                s.j[body..].iter().all(|&j| j as usize == s.i1 - 1),
                "padding of strip {}..{}: {:?}",
                s.i0,
                s.i1,
                &s.j[body..]
            );
        }
        assert!(strips > 1, "several strips");
        eprintln!("{strips} strips, {odd} with an odd count of groups");
    }
}
