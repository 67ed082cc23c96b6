//! The engine: `Engine::new(model, state)` → `run(n)` → `snapshot()`.
//!
//! One step of the modified velocity-Verlet scheme (Groot & Warren 1997; physics.md §3):
//!
//! ```text
//! r ← r + Δt v + ½ Δt² F/m             (then x-periodicity and the wall-crossing rule, §4.5)
//! ṽ = v + λ Δt F/m,   ω̃ = ω + λ Δt τ/I
//! F', τ' = forces(r, ṽ, ω̃, noise of this step)
//! v ← v + ½ Δt (F + F')/m,   ω ← ω + ½ Δt (τ + τ')/I
//! ```
//!
//! Neighbours: a cell list rebuilt every step by a counting sort (cells at least the largest
//! cutoff, x-major order). Pair forces are summed in a fixed order that does not depend on the
//! thread count: the cell columns are cut into an even number of strips (fixed by the box, not by
//! the threads); a strip writes only to its own cells and the first column of the next strip, so
//! even strips run in parallel, then odd strips. Results are bitwise equal on any thread count.
//!
//! Within a cell, the half stencil is walked as at most a few contiguous j ranges (cells that
//! follow each other in the cell order and share a periodic shift are merged); with AVX2 the
//! ranges are scanned four candidates at a time and the accepted pairs compacted branch-free into
//! a batch, whose noise and forces `pairs` evaluates in SIMD. The scalar path (no AVX2) visits the
//! same pairs in the same order and computes the same IEEE operations, so trajectories do not
//! depend on the CPU.

use crate::domain::Domain;
use crate::error::{invalid_model, invalid_state, Error, Result};
use crate::forces::wall::WallCtx;
use crate::forces::{fdpd_pair, wall_force, PairParams, WallParams};
use crate::membranes::beads::Beads;
use crate::membranes::{self, bounce, Membrane};
use crate::model::Model;
use crate::observe::{self, Fields, Thermo};
use crate::pairs::{self, PairBatch, PairEnv, PairOut, BATCH};
use crate::parallel::{chunk, chunks, Pool, Strips, SyncPtr};
use crate::rng::{self, Noise};
use crate::state::State;
use crate::walls::crossing::{Crossing, Reversed};
use crate::walls::Walls;

/// The cell grid of the neighbour search.
#[derive(Debug, Clone, Copy)]
struct Grid {
    ncx: usize,
    ncy: usize,
    inv_csx: f64,
    inv_csy: f64,
}

impl Grid {
    #[inline(always)]
    fn cell(&self, x: f64, y: f64) -> usize {
        let cx = ((x * self.inv_csx) as isize).clamp(0, self.ncx as isize - 1) as usize;
        let cy = ((y * self.inv_csy) as isize).clamp(0, self.ncy as isize - 1) as usize;
        cx * self.ncy + cy
    }
}

/// Working copies of the particles in cell order (velocities are the predicted ṽ, ω̃).
#[derive(Debug, Default, Clone)]
pub(crate) struct Work {
    pub(crate) x: Vec<f64>,
    pub(crate) y: Vec<f64>,
    pub(crate) vx: Vec<f64>,
    pub(crate) vy: Vec<f64>,
    pub(crate) spin: Vec<f64>,
    pub(crate) fx: Vec<f64>,
    pub(crate) fy: Vec<f64>,
    pub(crate) tq: Vec<f64>,
    pub(crate) id: Vec<u32>,
    pub(crate) kind: Vec<u8>,
}

impl Work {
    fn resize(&mut self, n: usize) {
        for v in [
            &mut self.x,
            &mut self.y,
            &mut self.vx,
            &mut self.vy,
            &mut self.spin,
            &mut self.fx,
            &mut self.fy,
            &mut self.tq,
        ] {
            v.resize(n, 0.0);
        }
        self.id.resize(n, 0);
        self.kind.resize(n, 0);
        // x and y carry LANES padding entries so that the vector scan may load whole registers
        // past the last particle (the padded lanes are masked off).
        self.x.resize(n + LANES, 0.0);
        self.y.resize(n + LANES, 0.0);
    }
}

/// Doubles per vector register in the candidate scan.
const LANES: usize = 4;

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

struct Out {
    fx: SyncPtr<f64>,
    fy: SyncPtr<f64>,
    tq: SyncPtr<f64>,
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
    fn flush<const T: bool>(&self, b: &mut Batch, out: &Out, virial: &mut f64) {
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
        out: &Out,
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
        out: &Out,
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
        out: &Out,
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
    fn strip<const T: bool>(&self, c0: usize, c1: usize, out: &Out) -> f64 {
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

/// A running simulation.
pub struct Engine {
    model: Model,
    nk: usize,
    params: Vec<PairParams>,
    transverse: bool,
    wall: WallParams,
    walls: Walls,
    grid: Grid,
    strips: Strips,
    pool: Pool,
    threads: usize,
    max_disp2: f64,
    st: State,
    step: u64,
    crossings: u64,
    virial: f64,
    fields: Option<Fields>,
    cell_start: Vec<u32>,
    cell_of: Vec<u32>,
    order: Vec<u32>,
    work: Work,
    /// The pair table of the cell loop: long pairs masked (they are searched apart).
    grid_params: Vec<PairParams>,
    /// Per kind pair: whether it is a long pair (cutoff beyond the grid cell).
    long: Vec<bool>,
    /// Identifiers of the particles whose kind takes part in a long pair.
    long_ids: Vec<u32>,
    /// Master index of each identifier (u32::MAX for unused identifiers).
    index_of_id: Vec<u32>,
    /// Cell-order index of each master index (inverse of `order`).
    inv_order: Vec<u32>,
    /// Per-thread cell counts of the binning, then their first slots (`bin`).
    hist: Vec<u32>,
    /// Which capsule and ring place each identifier has.
    beads: Beads,
    /// The bounce-back of impermeable membranes (scratch kept between steps).
    bouncer: bounce::Bouncer,
    /// Reflections off impermeable membranes since this engine was built.
    bounce_stats: bounce::BounceStats,
}

/// A pair entry that never interacts (finite, so masking it cannot make NaN).
const MASKED: PairParams = PairParams {
    a: 0.0,
    gamma_par: 0.0,
    gamma_perp: 0.0,
    sigma_par_dt: 0.0,
    sigma_perp_dt: 0.0,
    r_cut: 0.0,
    inv_r_cut: 0.0,
};

/// The cell-loop table (long pairs masked) and the long-pair flags.
fn grid_table(model: &Model, all: &[PairParams]) -> (Vec<PairParams>, Vec<bool>) {
    let cut = model.grid_cutoff();
    let long: Vec<bool> = all.iter().map(|p| p.r_cut > cut).collect();
    let grid = all
        .iter()
        .zip(&long)
        .map(|(p, &l)| if l { MASKED } else { *p })
        .collect();
    (grid, long)
}

impl Engine {
    /// Builds an engine. With `recompute_forces` the forces and torques of `state` are replaced
    /// by an evaluation at the current positions and velocities (noise of step `step`); without
    /// it they are taken as given (restart from a checkpoint, bitwise).
    pub fn new(
        model: Model,
        mut state: State,
        step: u64,
        threads: usize,
        recompute_forces: bool,
    ) -> Result<Engine> {
        model.validate()?;
        if threads == 0 {
            return Err(invalid_model("threads", "must be >= 1"));
        }
        let nk = model.kinds.len();
        if recompute_forces {
            let n = state.x.len();
            state.fx = vec![0.0; n];
            state.fy = vec![0.0; n];
            state.torque = vec![0.0; n];
        }
        state.validate(nk)?;
        let cut = model.grid_cutoff();
        let ncx = (model.lx / cut).floor() as usize;
        let ncy = ((model.ly / cut).floor() as usize).max(1);
        let grid = Grid {
            ncx,
            ncy,
            inv_csx: ncx as f64 / model.lx,
            inv_csy: ncy as f64 / model.ly,
        };
        let strips = Strips::new(ncx);
        let walls = Walls::new(
            &model.polylines,
            model.lx,
            model.ly,
            ncx,
            ncy,
            model.wall.r_cut + 0.5 * cut,
        );
        let pool = Pool::new(threads)?;
        let min_cut = model
            .pairs
            .iter()
            .map(|p| p.r_cut)
            .fold(model.wall.r_cut, f64::min);
        let transverse = model.pairs.iter().any(|p| p.gamma_perp > 0.0);
        let n = state.len();
        let params = PairParams::table(&model);
        let (grid_params, long) = grid_table(&model, &params);
        let max_id = state.id.iter().copied().max().unwrap_or(0) as usize;
        if max_id > 16 * n + 1024 {
            return Err(invalid_state(
                "id",
                format!("identifiers must be dense (largest {max_id} for {n} particles)"),
            ));
        }
        let mut index_of_id = vec![u32::MAX; max_id + 1];
        for (k, &id) in state.id.iter().enumerate() {
            index_of_id[id as usize] = k as u32;
        }
        let beads = Beads::new(&model, &index_of_id)?;
        let long_kind: Vec<bool> = (0..nk).map(|k| (0..nk).any(|j| long[k * nk + j])).collect();
        let mut long_ids: Vec<u32> = state
            .id
            .iter()
            .zip(&state.kind)
            .filter(|(_, &k)| long_kind[k as usize])
            .map(|(&id, _)| id)
            .collect();
        long_ids.sort_unstable();
        let mut e = Engine {
            grid_params,
            long,
            long_ids,
            index_of_id,
            inv_order: vec![0; n],
            hist: Vec::new(),
            beads,
            bouncer: bounce::Bouncer::default(),
            bounce_stats: bounce::BounceStats::default(),
            params,
            wall: WallParams::of(&model),
            nk,
            transverse,
            walls,
            grid,
            strips,
            pool,
            threads,
            max_disp2: (0.25 * min_cut).powi(2),
            st: state,
            step,
            crossings: 0,
            virial: 0.0,
            fields: None,
            cell_start: vec![0; ncx * ncy + 1],
            cell_of: vec![0; n],
            order: vec![0; n],
            work: Work::default(),
            model,
        };
        e.check_positions()?;
        if !e.model.spin {
            e.st.spin.iter_mut().for_each(|w| *w = 0.0);
        }
        if recompute_forces {
            e.compute_forces(0.0);
            e.scatter_forces_only();
        }
        Ok(e)
    }

    fn check_positions(&self) -> Result<()> {
        let m = &self.model;
        for i in 0..self.st.len() {
            let (x, y) = (self.st.x[i], self.st.y[i]);
            let id = self.st.id[i];
            if !(0.0..m.lx).contains(&x)
                || !(0.0..=m.ly).contains(&y)
                || (m.periodic_y && y >= m.ly)
            {
                return Err(invalid_state(
                    "x",
                    format!(
                        "particle {id} at ({x}, {y}) is outside the box [0, {}) x [0, {})",
                        m.lx, m.ly
                    ),
                ));
            }
            if self.walls.contains(x, y) {
                return Err(invalid_state(
                    "x",
                    format!("particle {id} at ({x}, {y}) is inside a wall"),
                ));
            }
        }
        Ok(())
    }

    /// The model this engine runs.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Current step number.
    pub fn step(&self) -> u64 {
        self.step
    }

    /// Number of worker threads.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// A copy of the state (arrays in the engine's current order; use `id` for identity).
    pub fn snapshot(&self) -> State {
        self.st.clone()
    }

    /// Borrow the state.
    pub fn state(&self) -> &State {
        &self.st
    }

    /// Changes the time step (soft start); σ/√Δt is recomputed.
    pub fn set_dt(&mut self, dt: f64) -> Result<()> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(invalid_model(
                "dt",
                format!("must be a finite number > 0, got {dt}"),
            ));
        }
        self.model.dt = dt;
        self.params = PairParams::table(&self.model);
        self.grid_params = grid_table(&self.model, &self.params).0;
        self.wall = WallParams::of(&self.model);
        Ok(())
    }

    /// Changes the body force.
    pub fn set_body_force(&mut self, f: [f64; 2]) -> Result<()> {
        if !(f[0].is_finite() && f[1].is_finite()) {
            return Err(invalid_model("body_force", "must be finite"));
        }
        self.model.body_force = f;
        Ok(())
    }

    /// Starts accumulating binned fields on an `nx` × `ny` grid every `every` steps.
    pub fn enable_fields(&mut self, nx: usize, ny: usize, every: u64) -> Result<()> {
        if nx == 0 || ny == 0 || every == 0 {
            return Err(invalid_model("fields", "bins and interval must be >= 1"));
        }
        self.fields = Some(Fields::new(nx, ny, self.nk, every));
        Ok(())
    }

    /// The binned field sums accumulated so far (None if not enabled).
    pub fn fields(&self) -> Option<&Fields> {
        self.fields.as_ref()
    }

    /// Restores saved field sums (resume); the length must match the enabled grid.
    pub fn restore_fields(&mut self, sums: &[f64], samples: u64) -> Result<()> {
        let Some(f) = self.fields.as_mut() else {
            return Err(invalid_state("fields", "fields are not enabled"));
        };
        if f.restore(sums, samples) {
            Ok(())
        } else {
            Err(invalid_state(
                "fields",
                format!(
                    "saved sums have {} entries, the grid needs {}",
                    sums.len(),
                    f.sums.len()
                ),
            ))
        }
    }

    /// Clears the field sums.
    pub fn reset_fields(&mut self) {
        if let Some(f) = self.fields.as_mut() {
            f.reset();
        }
    }

    /// Instantaneous thermodynamic sums.
    pub fn thermo(&self) -> Thermo {
        let mut t = observe::thermo(&self.st, self.model.mass, self.model.inertia);
        t.step = self.step;
        t.virial_sum = self.virial;
        t.wall_crossings = self.crossings;
        t
    }

    /// Wall crossings (particles mirrored back) since this engine was built.
    pub fn wall_crossings(&self) -> u64 {
        self.crossings
    }

    /// Advances `n` steps.
    pub fn run(&mut self, n: u64) -> Result<()> {
        for _ in 0..n {
            self.step_once()?;
        }
        Ok(())
    }

    fn step_once(&mut self) -> Result<()> {
        let dt = self.model.dt;
        let inv_m = 1.0 / self.model.mass;
        let half_dt2_m = 0.5 * dt * dt * inv_m;
        let domain = Domain::of(&self.model);
        let (lx, ly, periodic_y) = (domain.lx, domain.ly, domain.periodic_y);
        let n = self.st.len();
        let max_disp2 = self.max_disp2;
        let step = self.step;
        self.begin_bounce(domain);
        let walls = &self.walls;
        let has_walls = !self.model.polylines.is_empty();
        let wall_velocity: Vec<[f64; 2]> =
            self.model.polylines.iter().map(|p| p.velocity).collect();
        let wall_velocity = &wall_velocity;
        let bouncer = &self.bouncer;
        let bouncing = bouncer.is_active();
        let st = &mut self.st;
        let p = (
            SyncPtr(st.x.as_mut_ptr()),
            SyncPtr(st.y.as_mut_ptr()),
            SyncPtr(st.vx.as_mut_ptr()),
            SyncPtr(st.vy.as_mut_ptr()),
            SyncPtr(st.spin.as_mut_ptr()),
            SyncPtr(st.fx.as_mut_ptr()),
            SyncPtr(st.fy.as_mut_ptr()),
            SyncPtr(st.torque.as_mut_ptr()),
        );
        let ids = &st.id;
        type ChunkResult = (u64, Option<Error>, Vec<bounce::Candidate>);
        let results: Vec<ChunkResult> = self.pool.map(chunks(n), |c| {
            let mut crossed = 0u64;
            let mut near = Vec::new();
            for i in chunk(c, n) {
                // SAFETY: chunks are disjoint index ranges.
                unsafe {
                    let (x, y, vx, vy) = (p.0.at(i), p.1.at(i), p.2.at(i), p.3.at(i));
                    let (w, fx, fy, tq) = (p.4.at(i), p.5.at(i), p.6.at(i), p.7.at(i));
                    let ddx = dt * *vx + half_dt2_m * *fx;
                    let ddy = dt * *vy + half_dt2_m * *fy;
                    let d2 = ddx * ddx + ddy * ddy;
                    if d2.is_nan() || d2 > max_disp2 {
                        let msg = if d2.is_finite() {
                            format!(
                                "moved {:.3} in one step (limit {:.3})",
                                d2.sqrt(),
                                max_disp2.sqrt()
                            )
                        } else {
                            "position, velocity or force is not finite".to_string()
                        };
                        return (
                            crossed,
                            Some(Error::BlowUp {
                                step: step + 1,
                                id: ids[i],
                                message: msg,
                            }),
                            near,
                        );
                    }
                    let mut nx = *x + ddx;
                    let mut ny = *y + ddy;
                    let mut mirrored = false;
                    if has_walls {
                        let reversed = Reversed {
                            vx: &mut *vx,
                            vy: &mut *vy,
                            spin: &mut *w,
                            fx: &mut *fx,
                            fy: &mut *fy,
                            torque: &mut *tq,
                        };
                        match walls.cross(wall_velocity, nx, ny, reversed) {
                            Crossing::Fluid => {}
                            Crossing::Mirrored(mx, my) => {
                                (nx, ny) = (mx, my);
                                crossed += 1;
                                mirrored = true;
                            }
                            Crossing::StillInside(nx, ny) => {
                                crossed += 1;
                                return (
                                    crossed,
                                    Some(Error::BlowUp {
                                        step: step + 1,
                                        id: ids[i],
                                        message: format!(
                                            "still inside a wall at ({nx}, {ny}) after mirroring"
                                        ),
                                    }),
                                    near,
                                );
                            }
                        }
                    }
                    let (nx, ny) = domain.shift_back(nx, ny);
                    if !periodic_y
                        && (!(-1.0..=ly + 1.0).contains(&ny)
                            || walls.is_solid(walls.cell_of(nx, ny)))
                    {
                        return (
                            crossed,
                            Some(Error::BlowUp {
                                step: step + 1,
                                id: ids[i],
                                message: format!("left the fluid region, now at ({nx}, {ny})"),
                            }),
                            near,
                        );
                    }
                    // guard the wrap against round-off to exactly lx
                    let nx = domain.seam_x(nx);
                    if bouncing && (mirrored || bouncer.near(nx, ny)) {
                        near.push(bounce::Candidate {
                            index: i as u32,
                            x0: *x,
                            y0: *y,
                        });
                    }
                    *x = nx;
                    *y = ny;
                }
            }
            (crossed, None, near)
        });
        let mut candidates = Vec::new();
        for (c, err, near) in results {
            self.crossings += c;
            if let Some(e) = err {
                return Err(e);
            }
            candidates.extend(near);
        }
        if bouncing {
            self.resolve_bounce(&candidates);
        }
        self.step += 1;
        let lambda_dt = self.model.lambda * dt;
        self.compute_forces(lambda_dt);
        self.kick_and_scatter();
        if self.step % self.model.sort_every == 0 {
            let order = std::mem::take(&mut self.order);
            self.st.permute(&order);
            self.order = order;
            for (k, &id) in self.st.id.iter().enumerate() {
                self.index_of_id[id as usize] = k as u32;
            }
        }
        if let Some(f) = self.fields.as_mut() {
            if self.step % f.every == 0 {
                f.accumulate(&self.st, lx, ly);
            }
        }
        Ok(())
    }

    /// Records the impermeable rings' start positions before a drift (physics.md §5.5).
    fn begin_bounce(&mut self, domain: Domain) {
        let ioi = &self.index_of_id;
        let rings: Vec<(Vec<usize>, usize)> = self
            .model
            .capsules
            .iter()
            .filter(|c| c.membrane == Membrane::Impermeable)
            .map(|c| {
                (
                    c.bead_ids
                        .iter()
                        .map(|&id| ioi[id as usize] as usize)
                        .collect(),
                    ioi[c.centre_id as usize] as usize,
                )
            })
            .collect();
        self.bouncer.begin(
            domain,
            &rings,
            &self.st.x,
            &self.st.y,
            self.max_disp2.sqrt(),
        );
    }

    /// Reflects the particles whose drift crossed an impermeable membrane (serial, in array
    /// order: the same on any thread count).
    fn resolve_bounce(&mut self, candidates: &[bounce::Candidate]) {
        let State {
            x, y, vx, vy, id, ..
        } = &mut self.st;
        let beads = &self.beads;
        let walls = &self.walls;
        let has_walls = !self.model.polylines.is_empty();
        let stats = self.bouncer.resolve(
            bounce::Particles { x, y, vx, vy },
            candidates,
            |i| beads.is_ring_bead(id[i]),
            |px, py| has_walls && walls.contains(px, py),
        );
        self.bounce_stats.bounces += stats.bounces;
        self.bounce_stats.fallbacks += stats.fallbacks;
        self.bounce_stats.failures += stats.failures;
    }

    /// Reflections off impermeable membranes since this engine was built: (reflections, of
    /// which needed a fallback position, particles left on the wrong side).
    pub fn membrane_bounces(&self) -> (u64, u64, u64) {
        let s = self.bounce_stats;
        (s.bounces, s.fallbacks, s.failures)
    }

    /// Identifiers of the particles (other than its own beads) inside the ring of capsule `c`
    /// (point in polygon, ring unwrapped about its centre bead), in identifier order.
    pub fn inside_capsule(&self, c: usize) -> Result<Vec<u32>> {
        let cap = self.model.capsules.get(c).ok_or_else(|| {
            invalid_model(
                "capsule",
                format!(
                    "no capsule {c} (the model has {})",
                    self.model.capsules.len()
                ),
            )
        })?;
        let d = Domain::of(&self.model);
        let ioi = &self.index_of_id;
        let ci = ioi[cap.centre_id as usize] as usize;
        let (cx, cy) = (self.st.x[ci], self.st.y[ci]);
        let (mut rx, mut ry) = (Vec::new(), Vec::new());
        for &id in &cap.bead_ids {
            let k = ioi[id as usize] as usize;
            rx.push(cx + d.image_x(self.st.x[k] - cx));
            ry.push(cy + d.image_y(self.st.y[k] - cy));
        }
        let lo = (
            rx.iter().copied().fold(f64::INFINITY, f64::min),
            ry.iter().copied().fold(f64::INFINITY, f64::min),
        );
        let hi = (
            rx.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            ry.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        );
        let mut ids: Vec<u32> = (0..self.st.len())
            .filter(|&i| {
                if self.beads.is_ring_bead_of(self.st.id[i], c) {
                    return false;
                }
                let px = cx + d.image_x(self.st.x[i] - cx);
                let py = cy + d.image_y(self.st.y[i] - cy);
                px >= lo.0
                    && px <= hi.0
                    && py >= lo.1
                    && py <= hi.1
                    && bounce::inside(&rx, &ry, px, py)
            })
            .map(|i| self.st.id[i])
            .collect();
        ids.sort_unstable();
        Ok(ids)
    }

    /// Bins particles, gathers the cell-ordered working copies with predicted velocities
    /// (ṽ = v + λΔt F/m; `lambda_dt` = λΔt) and evaluates all forces into `work.f*`.
    fn compute_forces(&mut self, lambda_dt: f64) {
        let n = self.st.len();
        let g = self.grid;
        self.bin();
        // gather
        self.work.resize(n);
        let st = &self.st;
        let order = &self.order;
        let (km, ki) = (lambda_dt / self.model.mass, lambda_dt / self.model.inertia);
        let spin_on = self.model.spin;
        let w = &mut self.work;
        let wp = (
            SyncPtr(w.x.as_mut_ptr()),
            SyncPtr(w.y.as_mut_ptr()),
            SyncPtr(w.vx.as_mut_ptr()),
            SyncPtr(w.vy.as_mut_ptr()),
            SyncPtr(w.spin.as_mut_ptr()),
            SyncPtr(w.id.as_mut_ptr()),
            SyncPtr(w.kind.as_mut_ptr()),
            SyncPtr(w.fx.as_mut_ptr()),
            SyncPtr(w.fy.as_mut_ptr()),
            SyncPtr(w.tq.as_mut_ptr()),
        );
        self.pool.for_each(chunks(n), |c| {
            for k in chunk(c, n) {
                let i = order[k] as usize;
                // SAFETY: chunks are disjoint ranges of k.
                unsafe {
                    *wp.0.at(k) = st.x[i];
                    *wp.1.at(k) = st.y[i];
                    *wp.2.at(k) = st.vx[i] + km * st.fx[i];
                    *wp.3.at(k) = st.vy[i] + km * st.fy[i];
                    *wp.4.at(k) = if spin_on {
                        st.spin[i] + ki * st.torque[i]
                    } else {
                        0.0
                    };
                    *wp.5.at(k) = st.id[i];
                    *wp.6.at(k) = st.kind[i];
                    *wp.7.at(k) = 0.0;
                    *wp.8.at(k) = 0.0;
                    *wp.9.at(k) = 0.0;
                }
            }
        });
        // pair forces, two phases of strips; the scan accepts pairs within the largest cutoff of
        // the cell loop (long pairs are masked there, so they must not widen it: a capsule's
        // rc = 1.5 would more than double the pairs evaluated and then masked)
        let r2_max = self
            .grid_params
            .iter()
            .map(|p| p.r_cut * p.r_cut)
            .fold(0.0, f64::max);
        let ctx = PairCtx {
            grid: g,
            lx: self.model.lx,
            ly: self.model.ly,
            periodic_y: self.model.periodic_y,
            cell_start: &self.cell_start,
            w: &self.work,
            params: &self.grid_params,
            nk: self.nk,
            r2_max,
            seed: self.model.seed,
            step: self.step,
            noise: self.model.noise,
            simd: pairs::have_avx2(),
        };
        let out = Out {
            fx: wp.7,
            fy: wp.8,
            tq: wp.9,
        };
        let transverse = self.transverse;
        let strip_virial = self.strips.run(&self.pool, |c0, c1| {
            if transverse {
                ctx.strip::<true>(c0, c1, &out)
            } else {
                ctx.strip::<false>(c0, c1, &out)
            }
        });
        let mut virial: f64 = strip_virial.iter().sum();
        virial += self.long_pairs_and_membranes();
        // walls and body force, per particle
        let wc = WallCtx::new(&self.walls, self.wall, &self.model, self.step);
        let work = &self.work;
        let wall_virial: Vec<f64> = self.pool.map(chunks(n), |c| {
            let mut v = 0.0;
            for k in chunk(c, n) {
                let (fx, fy, tq) = wc.force(work, k, &mut v);
                // SAFETY: chunks are disjoint ranges of k; pair phases are finished.
                unsafe {
                    *out.fx.at(k) += fx;
                    *out.fy.at(k) += fy;
                    *out.tq.at(k) += tq;
                }
            }
            v
        });
        virial += wall_virial.iter().sum::<f64>();
        self.virial = virial;
    }

    /// Sorts the particles by cell into `order` and `cell_start`: a stable counting sort, so the
    /// order depends on the state only. The index range is cut into one part per thread; each
    /// part is counted and then scattered on its own, after a serial pass that gives part p of
    /// cell c its first slot (all parts before p in cell c, then p). This is the serial stable
    /// sort's result for any number of parts, so the thread count never changes it.
    fn bin(&mut self) {
        let n = self.st.len();
        let g = self.grid;
        let ncell = g.ncx * g.ncy;
        let parts = self.threads.clamp(1, n.max(1));
        let per = n.div_ceil(parts);
        self.cell_of.resize(n, 0);
        self.order.resize(n, 0);
        self.hist.resize(parts * ncell, 0);
        let (hp, cp) = (
            SyncPtr(self.hist.as_mut_ptr()),
            SyncPtr(self.cell_of.as_mut_ptr()),
        );
        let (x, y) = (&self.st.x, &self.st.y);
        self.pool.for_each(parts, |p| {
            // SAFETY: part p owns row p of hist and the index range [p·per, (p+1)·per).
            let h = unsafe { std::slice::from_raw_parts_mut(hp.at(p * ncell), ncell) };
            h.fill(0);
            for i in p * per..((p + 1) * per).min(n) {
                let c = g.cell(x[i], y[i]);
                unsafe { *cp.at(i) = c as u32 };
                h[c] += 1;
            }
        });
        let mut next = 0u32;
        for c in 0..ncell {
            self.cell_start[c] = next;
            for p in 0..parts {
                let h = &mut self.hist[p * ncell + c];
                let count = *h;
                *h = next;
                next += count;
            }
        }
        self.cell_start[ncell] = next;
        // fresh pointers: the serial pass above borrowed hist mutably
        let hp = SyncPtr(self.hist.as_mut_ptr());
        let op = SyncPtr(self.order.as_mut_ptr());
        let cell_of = &self.cell_of;
        self.pool.for_each(parts, |p| {
            // SAFETY: row p is part p's; the slots it hands out are disjoint from every other
            // part's (they are counted apart above) and lie below n.
            let h = unsafe { std::slice::from_raw_parts_mut(hp.at(p * ncell), ncell) };
            for i in p * per..((p + 1) * per).min(n) {
                let c = cell_of[i] as usize;
                unsafe { *op.at(h[c] as usize) = i as u32 };
                h[c] += 1;
            }
        });
    }

    /// Long pairs (capsule–capsule, rc = 1.5) by a direct search over their few particles, with
    /// the bonded-neighbour rule of physics.md §5.4, and the elastic membrane forces. Serial, in
    /// identifier order, so the sums do not depend on the thread count. Returns Σ r·F^C.
    fn long_pairs_and_membranes(&mut self) -> f64 {
        if self.long_ids.is_empty() && self.model.capsules.is_empty() {
            return 0.0;
        }
        let n = self.st.len();
        for k in 0..n {
            self.inv_order[self.order[k] as usize] = k as u32;
        }
        let (inv, ioi) = (&self.inv_order, &self.index_of_id);
        let sorted = |id: u32| inv[ioi[id as usize] as usize] as usize;
        let Work {
            x,
            y,
            vx,
            vy,
            spin,
            id,
            kind,
            fx: afx,
            fy: afy,
            tq: atq,
        } = &mut self.work;
        let m = &self.model;
        let domain = Domain::of(m);
        let nk = self.nk;
        let mut virial = 0.0;
        let idx: Vec<usize> = self.long_ids.iter().map(|&id| sorted(id)).collect();
        for a in 0..idx.len() {
            let i = idx[a];
            let ki = kind[i] as usize;
            for &j in &idx[a + 1..] {
                let kj = kind[j] as usize;
                if !self.long[ki * nk + kj] {
                    continue;
                }
                let p = &self.params[ki * nk + kj];
                let dx = domain.image_x(x[i] - x[j]);
                let dy = domain.image_y(y[i] - y[j]);
                let r2 = dx * dx + dy * dy;
                if r2 >= p.r_cut * p.r_cut || r2 == 0.0 {
                    continue;
                }
                let conservative = self.beads.conservative_factor(m, id[i], id[j]);
                let (xi1, xi2) = rng::pair_noise(m.seed, m.noise, self.step, id[i], id[j]);
                let f = fdpd_pair::<true>(
                    p,
                    dx,
                    dy,
                    r2.sqrt(),
                    vx[i] - vx[j],
                    vy[i] - vy[j],
                    0.5 * (spin[i] + spin[j]),
                    xi1,
                    xi2,
                    conservative,
                );
                afx[i] += f.fx;
                afy[i] += f.fy;
                afx[j] -= f.fx;
                afy[j] -= f.fy;
                atq[i] += f.torque;
                atq[j] += f.torque;
                virial += f.virial;
            }
        }
        for cap in &m.capsules {
            let c = sorted(cap.centre_id);
            let beads: Vec<usize> = cap.bead_ids.iter().map(|&id| sorted(id)).collect();
            let (cx, cy) = (x[c], y[c]);
            let xs: Vec<f64> = beads.iter().map(|&k| x[k]).collect();
            let ys: Vec<f64> = beads.iter().map(|&k| y[k]).collect();
            let xs = membranes::unwrap_x(cx, &xs, m.lx);
            let (mut bfx, mut bfy) = (vec![0.0; beads.len()], vec![0.0; beads.len()]);
            let (fcx, fcy) =
                membranes::add_forces(cap, m.kbt, cx, cy, &xs, &ys, &mut bfx, &mut bfy);
            for (b, &k) in beads.iter().enumerate() {
                afx[k] += bfx[b];
                afy[k] += bfy[b];
            }
            afx[c] += fcx;
            afy[c] += fcy;
        }
        virial
    }

    /// Second half-kick with the new forces, and stores them (master order).
    fn kick_and_scatter(&mut self) {
        let n = self.st.len();
        let half_dt = 0.5 * self.model.dt;
        let (inv_m, inv_i) = (1.0 / self.model.mass, 1.0 / self.model.inertia);
        let spin_on = self.model.spin;
        let st = &mut self.st;
        let p = (
            SyncPtr(st.vx.as_mut_ptr()),
            SyncPtr(st.vy.as_mut_ptr()),
            SyncPtr(st.spin.as_mut_ptr()),
            SyncPtr(st.fx.as_mut_ptr()),
            SyncPtr(st.fy.as_mut_ptr()),
            SyncPtr(st.torque.as_mut_ptr()),
        );
        let order = &self.order;
        let w = &self.work;
        self.pool.for_each(chunks(n), |c| {
            for k in chunk(c, n) {
                let i = order[k] as usize;
                // SAFETY: order is a permutation, so each i is written by one k only.
                unsafe {
                    *p.0.at(i) += half_dt * (*p.3.at(i) + w.fx[k]) * inv_m;
                    *p.1.at(i) += half_dt * (*p.4.at(i) + w.fy[k]) * inv_m;
                    *p.3.at(i) = w.fx[k];
                    *p.4.at(i) = w.fy[k];
                    if spin_on {
                        *p.2.at(i) += half_dt * (*p.5.at(i) + w.tq[k]) * inv_i;
                        *p.5.at(i) = w.tq[k];
                    } else {
                        *p.5.at(i) = 0.0;
                    }
                }
            }
        });
    }

    fn scatter_forces_only(&mut self) {
        for k in 0..self.st.len() {
            let i = self.order[k] as usize;
            self.st.fx[i] = self.work.fx[k];
            self.st.fy[i] = self.work.fy[k];
            self.st.torque[i] = if self.model.spin {
                self.work.tq[k]
            } else {
                0.0
            };
        }
    }

    /// Forces and torques at the current positions and velocities (no predictor), with the noise
    /// of the current step, through the cell list; master order. The state is not changed.
    pub fn evaluate_forces(&mut self) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        self.compute_forces(0.0);
        let n = self.st.len();
        let (mut fx, mut fy, mut tq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for k in 0..n {
            let i = self.order[k] as usize;
            fx[i] = self.work.fx[k];
            fy[i] = self.work.fy[k];
            tq[i] = self.work.tq[k];
        }
        (fx, fy, tq)
    }

    /// The test oracle: the same pair forces by an O(N²) search over all pairs (minimum image),
    /// plus walls and body force; master order.
    pub fn evaluate_forces_bruteforce(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let st = &self.st;
        let m = &self.model;
        let domain = Domain::of(m);
        let n = st.len();
        let (mut fx, mut fy, mut tq) = (
            vec![m.body_force[0]; n],
            vec![m.body_force[1]; n],
            vec![0.0; n],
        );
        let spin = |i: usize| if m.spin { st.spin[i] } else { 0.0 };
        for i in 0..n {
            for j in i + 1..n {
                let dx = domain.image_x(st.x[i] - st.x[j]);
                let dy = domain.image_y(st.y[i] - st.y[j]);
                let p = &self.params[st.kind[i] as usize * self.nk + st.kind[j] as usize];
                let r2 = dx * dx + dy * dy;
                if r2 >= p.r_cut * p.r_cut || r2 == 0.0 {
                    continue;
                }
                let (xi1, xi2) = rng::pair_noise(m.seed, m.noise, self.step, st.id[i], st.id[j]);
                let f = fdpd_pair::<true>(
                    p,
                    dx,
                    dy,
                    r2.sqrt(),
                    st.vx[i] - st.vx[j],
                    st.vy[i] - st.vy[j],
                    0.5 * (spin(i) + spin(j)),
                    xi1,
                    xi2,
                    self.beads.conservative_factor(m, st.id[i], st.id[j]),
                );
                fx[i] += f.fx;
                fy[i] += f.fy;
                fx[j] -= f.fx;
                fy[j] -= f.fy;
                tq[i] += f.torque;
                tq[j] += f.torque;
            }
            self.walls.for_each_nearest(st.x[i], st.y[i], |near| {
                let h = near.signed;
                if h > 0.0 && h < self.wall.r_cut {
                    let (xi1, xi2) =
                        rng::wall_noise(m.seed, m.noise, self.step, st.id[i], near.polyline);
                    let u = m.polylines[near.polyline as usize].velocity;
                    let f = wall_force(
                        &self.wall,
                        st.x[i] - near.wx,
                        st.y[i] - near.wy,
                        h,
                        st.vx[i] - u[0],
                        st.vy[i] - u[1],
                        spin(i),
                        xi1,
                        xi2,
                    );
                    fx[i] += f.fx;
                    fy[i] += f.fy;
                    tq[i] += f.torque;
                }
            });
        }
        for cap in &m.capsules {
            let c = self.index_of_id[cap.centre_id as usize] as usize;
            let beads: Vec<usize> = cap
                .bead_ids
                .iter()
                .map(|&id| self.index_of_id[id as usize] as usize)
                .collect();
            let xs: Vec<f64> = beads.iter().map(|&k| st.x[k]).collect();
            let ys: Vec<f64> = beads.iter().map(|&k| st.y[k]).collect();
            let xs = membranes::unwrap_x(st.x[c], &xs, m.lx);
            let (mut bfx, mut bfy) = (vec![0.0; beads.len()], vec![0.0; beads.len()]);
            let (fcx, fcy) =
                membranes::add_forces(cap, m.kbt, st.x[c], st.y[c], &xs, &ys, &mut bfx, &mut bfy);
            for (b, &k) in beads.iter().enumerate() {
                fx[k] += bfx[b];
                fy[k] += bfy[b];
            }
            fx[c] += fcx;
            fy[c] += fcy;
        }
        (fx, fy, tq)
    }

    /// Signed distances of a point to every wall polyline (positive in the fluid).
    pub fn wall_distances(&self, x: f64, y: f64) -> Vec<f64> {
        self.walls.signed_distances(self.model.lx, x, y)
    }
}
