//! The pair loop of the cell list: every pair within the grid's cutoff once, in a fixed order.
//!
//! A strip of cell columns walks its cells in x-major order; within a cell, the half stencil
//! (cx, cy+1), (cx+1, cy−1), (cx+1, cy), (cx+1, cy+1) is walked as at most a few contiguous j
//! ranges (cells that follow each other in the cell order and share a periodic shift are merged).
//! With AVX2 the ranges are scanned four candidates at a time and the accepted pairs compacted
//! branch-free into a batch, whose noise and forces `pairs` evaluates in SIMD. The scalar path (no
//! AVX2) visits the same pairs in the same order and computes the same IEEE operations, so
//! trajectories do not depend on the CPU.

use super::cells::{CellList, Grid};
use super::work::{ForcePtrs, Work, LANES};
use crate::domain::Domain;
use crate::forces::PairParams;
use crate::pairs::{self, PairBatch, PairEnv, PairOut, BATCH};
use crate::parallel::Pool;
use crate::rng::Noise;

/// What the pair loop needs besides the particles and the cells.
pub(crate) struct PairSetup<'a> {
    pub domain: Domain,
    /// The cell loop's table (long pairs masked), `nk × nk`.
    pub params: &'a [PairParams],
    pub nk: usize,
    pub seed: u32,
    pub step: u64,
    pub noise: Noise,
    /// Whether any kind pair has γ⊥ > 0 (full FDPD; otherwise the Groot–Warren kernel).
    pub transverse: bool,
}

/// Adds the pair forces of the cell list to `work.fx`, `fy`, `tq`: the strips in two phases
/// (even strips in parallel, then odd ones); returns Σ r·F^C, summed in strip order.
pub(crate) fn add_pair_forces(
    pool: &Pool,
    cells: &CellList,
    work: &mut Work,
    s: &PairSetup,
) -> f64 {
    // the scan accepts pairs within the largest cutoff of the cell loop (long pairs are masked
    // there, so they must not widen it: a capsule's rc = 1.5 would more than double the pairs
    // evaluated and then masked)
    let r2_max = s
        .params
        .iter()
        .map(|p| p.r_cut * p.r_cut)
        .fold(0.0, f64::max);
    let out = work.force_ptrs();
    let ctx = PairCtx {
        grid: cells.grid,
        lx: s.domain.lx,
        ly: s.domain.ly,
        periodic_y: s.domain.periodic_y,
        cell_start: &cells.cell_start,
        w: work,
        params: s.params,
        nk: s.nk,
        r2_max,
        seed: s.seed,
        step: s.step,
        noise: s.noise,
        simd: pairs::have_avx2(),
    };
    let transverse = s.transverse;
    let strip_virial = cells.strips.run(pool, |c0, c1| {
        if transverse {
            ctx.strip::<true>(c0, c1, &out)
        } else {
            ctx.strip::<false>(c0, c1, &out)
        }
    });
    strip_virial.iter().sum()
}

/// For a 4-bit lane mask, the 32-bit lane indices that move the selected 64-bit lanes to the
/// front in order (`COMPRESS64`) or the selected 32-bit lanes 0..4 (`COMPRESS32`).
const COMPRESS64: [[u32; 8]; 16] = compress_table(true);
const COMPRESS32: [[u32; 8]; 16] = compress_table(false);

const fn compress_table(wide: bool) -> [[u32; 8]; 16] {
    let mut t = [[0u32; 8]; 16];
    let mut m = 0;
    while m < 16 {
        let mut k = 0;
        let mut lane = 0;
        while lane < 4 {
            if m & (1 << lane) != 0 {
                if wide {
                    t[m][2 * k] = 2 * lane as u32;
                    t[m][2 * k + 1] = 2 * lane as u32 + 1;
                } else {
                    t[m][k] = lane as u32;
                }
                k += 1;
            }
            lane += 1;
        }
        m += 1;
    }
    t
}

/// Read-only context of the pair loop.
struct PairCtx<'a> {
    grid: Grid,
    lx: f64,
    ly: f64,
    periodic_y: bool,
    cell_start: &'a [u32],
    w: &'a Work,
    params: &'a [PairParams],
    nk: usize,
    r2_max: f64,
    seed: u32,
    step: u64,
    noise: Noise,
    simd: bool,
}

struct Batch {
    i: [u32; BATCH],
    j: [u32; BATCH],
    p: PairBatch,
    out: PairOut,
}

impl<'a> PairCtx<'a> {
    /// Evaluates the batched pairs (noise and kernel in `pairs`, SIMD where the CPU allows),
    /// then the scatter in lane order.
    #[inline(always)]
    fn flush<const T: bool>(&self, b: &mut Batch, out: &ForcePtrs, virial: &mut f64) {
        let w = self.w;
        let n = b.p.n;
        for l in 0..n {
            let (i, j) = (b.i[l] as usize, b.j[l] as usize);
            let (a, c) = (w.id[i], w.id[j]);
            b.p.id_lo[l] = a.min(c);
            b.p.id_hi[l] = a.max(c);
            b.p.kp[l] = (w.kind[i] as usize * self.nk + w.kind[j] as usize) as u32;
            b.p.dvx[l] = w.vx[i] - w.vx[j];
            b.p.dvy[l] = w.vy[i] - w.vy[j];
            b.p.wbar[l] = 0.5 * (w.spin[i] + w.spin[j]);
        }
        let env = PairEnv {
            params: self.params,
            seed: self.seed,
            step: self.step,
            noise: self.noise,
        };
        pairs::evaluate::<T>(&env, &b.p, &mut b.out, self.simd);
        let f = &b.out;
        for l in 0..n {
            let (i, j) = (b.i[l] as usize, b.j[l] as usize);
            *virial += f.vir[l];
            // SAFETY: i and j lie in cells owned by the running strip (see module docs).
            unsafe {
                *out.fx.at(i) += f.fx[l];
                *out.fy.at(i) += f.fy[l];
                *out.fx.at(j) -= f.fx[l];
                *out.fy.at(j) -= f.fy[l];
                if T {
                    *out.tq.at(i) += f.tq[l];
                    *out.tq.at(j) += f.tq[l];
                }
            }
        }
        b.p.n = 0;
    }

    /// Appends the pair when it is within the largest cutoff (branch-free compaction).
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

    /// Pushes the pairs (i, j), j in [t0, t1), with r_ij = (r_i − (sx, sy)) − r_j, in j order.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn scan<const T: bool>(
        &self,
        b: &mut Batch,
        out: &ForcePtrs,
        virial: &mut f64,
        i: usize,
        t0: usize,
        t1: usize,
        sx: f64,
        sy: f64,
    ) {
        let w = self.w;
        let (xi, yi) = (w.x[i] - sx, w.y[i] - sy);
        #[cfg(target_arch = "x86_64")]
        if self.simd {
            // SAFETY: simd is set only when the CPU has AVX2; t1 <= n and x, y have LANES
            // padding entries past n (Work::resize).
            unsafe { self.scan_avx2::<T>(b, out, virial, i, t0, t1, xi, yi) };
            return;
        }
        for j in t0..t1 {
            self.push::<T>(b, out, virial, i, j, xi - w.x[j], yi - w.y[j]);
        }
    }

    /// `scan` four candidates at a time: the same dx, dy, r2 and acceptance test per lane, the
    /// accepted lanes pushed in j order (so the batch is exactly the scalar path's).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn scan_avx2<const T: bool>(
        &self,
        b: &mut Batch,
        out: &ForcePtrs,
        virial: &mut f64,
        i: usize,
        t0: usize,
        t1: usize,
        xi: f64,
        yi: f64,
    ) {
        use std::arch::x86_64::*;
        let w = self.w;
        let (vxi, vyi) = (_mm256_set1_pd(xi), _mm256_set1_pd(yi));
        let r2max = _mm256_set1_pd(self.r2_max);
        let zero = _mm256_setzero_pd();
        let (px, py) = (w.x.as_ptr(), w.y.as_ptr());
        let iv = _mm_set1_epi32(i as i32);
        let mut j = t0;
        while j < t1 {
            // SAFETY: j < t1 <= n, and x, y hold n + LANES entries.
            let dx = _mm256_sub_pd(vxi, _mm256_loadu_pd(px.add(j)));
            let dy = _mm256_sub_pd(vyi, _mm256_loadu_pd(py.add(j)));
            let r2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
            let ok = _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_LT_OQ>(r2, r2max),
                _mm256_cmp_pd::<_CMP_GT_OQ>(r2, zero),
            );
            let left = t1 - j;
            let tail = if left >= LANES {
                0xF
            } else {
                (1u32 << left) - 1
            };
            let bits = (_mm256_movemask_pd(ok) as u32 & tail) as usize;
            // compress the accepted lanes to the front, in lane order, and append all four
            // (the batch has room: it is flushed while fewer than LANES slots are left)
            let perm64 = _mm256_loadu_si256(COMPRESS64[bits].as_ptr() as *const __m256i);
            let perm32 = _mm256_loadu_si256(COMPRESS32[bits].as_ptr() as *const __m256i);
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
            st(b.p.r2.as_mut_ptr().add(l), r2);
            let jv = _mm256_add_epi32(
                _mm256_set1_epi32(j as i32),
                _mm256_setr_epi32(0, 1, 2, 3, 0, 0, 0, 0),
            );
            let jc = _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(jv, perm32));
            _mm_storeu_si128(b.j.as_mut_ptr().add(l) as *mut __m128i, jc);
            _mm_storeu_si128(b.i.as_mut_ptr().add(l) as *mut __m128i, iv);
            b.p.n = l + bits.count_ones() as usize;
            if b.p.n > BATCH - LANES {
                self.flush::<T>(b, out, virial);
            }
            j += LANES;
        }
    }

    /// All pairs whose first particle lies in columns [c0, c1); returns Σ r·F^C.
    fn strip<const T: bool>(&self, c0: usize, c1: usize, out: &ForcePtrs) -> f64 {
        let g = self.grid;
        let mut virial = 0.0;
        let mut b = Batch {
            i: [0; BATCH],
            j: [0; BATCH],
            p: PairBatch::default(),
            out: PairOut::default(),
        };
        for cx in c0..c1 {
            let (cxn, sxn) = if cx + 1 == g.ncx {
                (0, self.lx)
            } else {
                (cx + 1, 0.0)
            };
            for cy in 0..g.ncy {
                let c = cx * g.ncy + cy;
                let (s0, s1) = (self.cell_start[c] as usize, self.cell_start[c + 1] as usize);
                if s0 == s1 {
                    continue;
                }
                // half stencil: (cx, cy+1), (cx+1, cy-1), (cx+1, cy), (cx+1, cy+1), as j ranges
                // with their shifts; neighbouring cells that are contiguous in the cell order
                // and share a shift are merged into one range (fewer, longer scans)
                let up = if cy + 1 < g.ncy {
                    Some((cy + 1, 0.0))
                } else if self.periodic_y {
                    Some((0, self.ly))
                } else {
                    None
                };
                let down = if cy > 0 {
                    Some((cy - 1, 0.0))
                } else if self.periodic_y {
                    Some((g.ncy - 1, -self.ly))
                } else {
                    None
                };
                let stencil = [
                    up.map(|(y, sy)| (cx, y, 0.0, sy)),
                    down.map(|(y, sy)| (cxn, y, sxn, sy)),
                    Some((cxn, cy, sxn, 0.0)),
                    up.map(|(y, sy)| (cxn, y, sxn, sy)),
                ];
                // segment 0 is the own cell from i + 1 (its start is set per i)
                let mut segs = [(0usize, 0usize, 0.0f64, 0.0f64); 5];
                segs[0] = (s0, s1, 0.0, 0.0);
                let mut ns = 1;
                for (ncx, ncy, sx, sy) in stencil.into_iter().flatten() {
                    let n = ncx * g.ncy + ncy;
                    let (t0, t1) = (self.cell_start[n] as usize, self.cell_start[n + 1] as usize);
                    let last = &mut segs[ns - 1];
                    if last.1 == t0 && last.2 == sx && last.3 == sy && n != c {
                        last.1 = t1;
                    } else {
                        segs[ns] = (t0, t1, sx, sy);
                        ns += 1;
                    }
                }
                for i in s0..s1 {
                    segs[0].0 = i + 1;
                    for &(t0, t1, sx, sy) in &segs[..ns] {
                        if t0 < t1 {
                            self.scan::<T>(&mut b, out, &mut virial, i, t0, t1, sx, sy);
                        }
                    }
                }
            }
        }
        self.flush::<T>(&mut b, out, &mut virial);
        virial
    }
}
