//! The drift of the modified velocity-Verlet step, r ← r + Δt v + ½ Δt² F/m (physics.md §3), in
//! parallel chunks of particles, with what happens to each moved particle: the blow-up guard
//! (a step longer than a quarter of the smallest cutoff stops the run), the wall-crossing rule
//! (`walls/crossing.rs`, §4.5), the periodic wrap (`domain.rs`) and, for impermeable membranes,
//! the candidates of the bounce-back (§5.5), which the engine resolves after the drift. With
//! walls it also records, per particle, whether the quiet cell of its new position is far
//! (`Walls::quiet`: no wall within the wall cutoff of any point of the cell): the wall force
//! of such a particle is the body force alone, which `forces/wall.rs` then adds without the
//! wall search.
//!
//! **Vector path.** Between walls (not periodic in y), eight consecutive particles on the
//! AVX-512 path (four on the AVX2 path) are drifted at once when all of them are the plain case:
//! a step within the limit, the new position inside the box along x (no wrap) and within the
//! fluid band along y, in a calm cell (`Walls::quiet`: no wall boundary passes through the
//! quiet cell and its centre is in the fluid, so the whole cell is fluid). For those the scalar code
//! crosses no wall, wraps nothing and raises no error, so the result is the same IEEE operations
//! (Δt v + ½ Δt² F/m as two products and a sum, no FMA; the cell by a correctly rounded division
//! and truncation), the cell's far flag (gathered with the calm bit), and the same bounce-back
//! candidates in index order. Calm reaches closer to a wall than far does (a boundary beyond
//! the cell's half diagonal, where far needs none within the wall cutoff plus it). The quiet
//! cells are the candidate cells split in three along each axis (`QUIET_SPLIT`), so the band
//! beside a flat wall that goes through the scalar code is 0.47 rc deep, and the particles
//! searched by the wall pass reach 1.47 rc from a wall instead of 2.9 (bench/RESULTS.md).
//! The
//! group's lanes that are not the plain case (a particle near a wall, one that wraps or steps
//! too far) then go through the scalar code, in index order, each on its own data (a lane's
//! scalar step touches only its particle), so a wall-side particle no longer sends its seven
//! neighbours in the group to the scalar code too. A group all plain, with no membrane to
//! bounce off, is stored at once.

use super::kick::Kick;
use super::predict::Predictor;
use super::StatePtrs;
use crate::domain::Domain;
use crate::error::{Error, Result};
use crate::membranes::bounce::{Bouncer, Candidate};
use crate::neighbors::verlet::{Pos4, Reach};
use crate::neighbors::work::Work;
use crate::pairs::SimdPath;
use crate::parallel::{pass_chunk, pass_chunks, Pool, SyncPtr};
use crate::state::State;
use crate::walls::crossing::{Crossing, Reversed};
use crate::walls::geometry::CALM;
use crate::walls::Walls;

/// What one chunk of the drift did: wall crossings, the error that stopped it, the particles
/// near an impermeable ring (in index order).
type ChunkResult = (u64, Option<Error>, Vec<Candidate>, Reach);

/// What a drift returns: the bounce-back's candidates in index order, and the rebuild test's
/// first pass over every other particle (`None` without reference positions): the engine adds
/// the candidates' displacements once the bounce-back has moved them.
pub(crate) type Drifted = (Vec<Candidate>, Option<Reach>);

/// The constants of one drift.
pub(crate) struct Drift<'a> {
    pub dt: f64,
    /// ½ Δt²/m.
    pub half_dt2_m: f64,
    /// The largest squared displacement of one step.
    pub max_disp2: f64,
    /// The step the drift leaves (errors name the next one).
    pub step: u64,
    pub domain: Domain,
    pub walls: &'a Walls,
    pub has_walls: bool,
    /// The velocity of each polyline.
    pub wall_velocity: &'a [[f64; 2]],
    /// The impermeable rings' bounce-back, begun for this drift.
    pub bouncer: &'a Bouncer,
    /// With walls: one flag per particle, set to 1 where the new position is in a far quiet
    /// cell (`Walls::is_far`), else 0 (valid only if the drift succeeds).
    pub far: Option<SyncPtr<u8>>,
    /// The SIMD path the vector drift may take (`Scalar`: none); the CPU must have it.
    pub path: SimdPath,
}

/// The constants of the vector drift of eight (`drift8`) or four (`drift4`) plain particles.
#[cfg(target_arch = "x86_64")]
struct Plain<'a> {
    dt: f64,
    half_dt2_m: f64,
    max_disp2: f64,
    lx: f64,
    ly: f64,
    /// The wall cells: width, height, count along x and y, and `Walls::quiet`.
    csx: f64,
    csy: f64,
    ncx: i32,
    ncy: i32,
    quiet: &'a [i32],
    /// Particles per group: 8 (AVX-512) or 4 (AVX2).
    lanes: usize,
    /// A box periodic along x and y without walls: plain is a step within the limit that
    /// wraps along neither axis (no fluid band, no wall cells).
    open: bool,
}

/// What the vector drift of a group gives: each lane's new position and far flag (of the
/// first four or eight lanes).
#[cfg(target_arch = "x86_64")]
#[derive(Default)]
struct Group {
    x: [f64; 8],
    y: [f64; 8],
    far: [u8; 8],
}

/// Drifts particles `i..i + 8` into `out` (writing nothing else) and returns the mask of
/// the lanes that are the plain case of the module docs: their positions and far flags are
/// the scalar code's; the others' are to be ignored (the caller runs the scalar code on them).
///
/// # Safety
/// The CPU has AVX-512F; `i + 8` is at most the length of every array of `p`, and no other
/// task writes these indices.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn drift8(c: &Plain, p: &StatePtrs, i: usize, out: &mut Group) -> u8 {
    use std::arch::x86_64::*;
    let ld = |a: SyncPtr<f64>| _mm512_loadu_pd(a.at(i));
    let (x, y, vx, vy, fx, fy) = (ld(p.x), ld(p.y), ld(p.vx), ld(p.vy), ld(p.fx), ld(p.fy));
    let (dt, h) = (_mm512_set1_pd(c.dt), _mm512_set1_pd(c.half_dt2_m));
    // the scalar `dt * vx + half_dt2_m * fx`, operation by operation
    let ddx = _mm512_add_pd(_mm512_mul_pd(dt, vx), _mm512_mul_pd(h, fx));
    let ddy = _mm512_add_pd(_mm512_mul_pd(dt, vy), _mm512_mul_pd(h, fy));
    let d2 = _mm512_add_pd(_mm512_mul_pd(ddx, ddx), _mm512_mul_pd(ddy, ddy));
    let px = _mm512_add_pd(x, ddx);
    let py = _mm512_add_pd(y, ddy);
    // a step within the limit (false for NaN), no wrap along x, inside the fluid band along y
    // (open: no wrap along y)
    let (y_lo, y_hi) = if c.open {
        (_mm512_setzero_pd(), _mm512_set1_pd(c.ly))
    } else {
        (_mm512_set1_pd(-1.0), _mm512_set1_pd(c.ly + 1.0))
    };
    let y_in = if c.open {
        _mm512_cmp_pd_mask::<_CMP_LT_OQ>(py, y_hi)
    } else {
        _mm512_cmp_pd_mask::<_CMP_LE_OQ>(py, y_hi)
    };
    let ok = _mm512_cmp_pd_mask::<_CMP_LE_OQ>(d2, _mm512_set1_pd(c.max_disp2))
        & _mm512_cmp_pd_mask::<_CMP_GE_OQ>(px, _mm512_setzero_pd())
        & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(px, _mm512_set1_pd(c.lx))
        & _mm512_cmp_pd_mask::<_CMP_GE_OQ>(py, y_lo)
        & y_in;
    _mm512_storeu_pd(out.x.as_mut_ptr(), px);
    _mm512_storeu_pd(out.y.as_mut_ptr(), py);
    if c.open || ok == 0 {
        return ok;
    }
    // `Walls::cell_of`: in the lanes that passed, px ≥ 0 and py ≥ −1, so the truncations are
    // small and the clamps are those of the scalar code (in the others the clamps keep the
    // gather inside the grid, and the lane is not plain whatever it reads)
    let zero = _mm256_setzero_si256();
    let cx = _mm512_cvttpd_epi32(_mm512_div_pd(px, _mm512_set1_pd(c.csx)));
    let cy = _mm512_cvttpd_epi32(_mm512_div_pd(py, _mm512_set1_pd(c.csy)));
    let cx = _mm256_min_epi32(_mm256_max_epi32(cx, zero), _mm256_set1_epi32(c.ncx - 1));
    let cy = _mm256_min_epi32(_mm256_max_epi32(cy, zero), _mm256_set1_epi32(c.ncy - 1));
    let cell = _mm256_add_epi32(_mm256_mullo_epi32(cx, _mm256_set1_epi32(c.ncy)), cy);
    // SAFETY: every cell index is clamped into the grid, whose words `quiet` holds.
    let word = _mm256_i32gather_epi32::<4>(c.quiet.as_ptr(), _mm256_srli_epi32::<4>(cell));
    // the cell's two bits (`Walls::quiet`: bits 2 (c mod 16) of word c / 16)
    let shift = _mm256_slli_epi32::<1>(_mm256_and_si256(cell, _mm256_set1_epi32(15)));
    let q = _mm256_srlv_epi32(word, shift);
    // the FAR bit of each lane as a byte (0 or 1), the CALM bit as the mask
    let far = _mm256_and_si256(_mm256_srli_epi32::<1>(q), _mm256_set1_epi32(1));
    let f = _mm512_cvtepi32_epi8(_mm512_zextsi256_si512(far));
    _mm_storel_epi64(out.far.as_mut_ptr() as *mut __m128i, f);
    let calm = _mm256_and_si256(q, _mm256_set1_epi32(CALM));
    ok & !(_mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(calm, zero))) as u8)
}

/// `drift8` for four particles with AVX2 (the same operations and tests, lane by lane).
///
/// # Safety
/// The CPU has AVX2; `i + 4` is at most the length of every array of `p`, and no other task
/// writes these indices.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn drift4(c: &Plain, p: &StatePtrs, i: usize, out: &mut Group) -> u8 {
    use std::arch::x86_64::*;
    let ld = |a: SyncPtr<f64>| _mm256_loadu_pd(a.at(i));
    let (x, y, vx, vy, fx, fy) = (ld(p.x), ld(p.y), ld(p.vx), ld(p.vy), ld(p.fx), ld(p.fy));
    let (dt, h) = (_mm256_set1_pd(c.dt), _mm256_set1_pd(c.half_dt2_m));
    // the scalar `dt * vx + half_dt2_m * fx`, operation by operation
    let ddx = _mm256_add_pd(_mm256_mul_pd(dt, vx), _mm256_mul_pd(h, fx));
    let ddy = _mm256_add_pd(_mm256_mul_pd(dt, vy), _mm256_mul_pd(h, fy));
    let d2 = _mm256_add_pd(_mm256_mul_pd(ddx, ddx), _mm256_mul_pd(ddy, ddy));
    let px = _mm256_add_pd(x, ddx);
    let py = _mm256_add_pd(y, ddy);
    // a step within the limit (false for NaN), no wrap along x, inside the fluid band along y
    // (open: no wrap along y)
    let and = _mm256_and_pd;
    let y_in = if c.open {
        and(
            _mm256_cmp_pd::<_CMP_GE_OQ>(py, _mm256_setzero_pd()),
            _mm256_cmp_pd::<_CMP_LT_OQ>(py, _mm256_set1_pd(c.ly)),
        )
    } else {
        and(
            _mm256_cmp_pd::<_CMP_GE_OQ>(py, _mm256_set1_pd(-1.0)),
            _mm256_cmp_pd::<_CMP_LE_OQ>(py, _mm256_set1_pd(c.ly + 1.0)),
        )
    };
    let ok = and(
        and(
            _mm256_cmp_pd::<_CMP_LE_OQ>(d2, _mm256_set1_pd(c.max_disp2)),
            _mm256_cmp_pd::<_CMP_GE_OQ>(px, _mm256_setzero_pd()),
        ),
        and(_mm256_cmp_pd::<_CMP_LT_OQ>(px, _mm256_set1_pd(c.lx)), y_in),
    );
    let ok = _mm256_movemask_pd(ok) as u8;
    _mm256_storeu_pd(out.x.as_mut_ptr(), px);
    _mm256_storeu_pd(out.y.as_mut_ptr(), py);
    if c.open || ok == 0 {
        return ok;
    }
    // `Walls::cell_of`, as in `drift8`
    let zero = _mm_setzero_si128();
    let cx = _mm256_cvttpd_epi32(_mm256_div_pd(px, _mm256_set1_pd(c.csx)));
    let cy = _mm256_cvttpd_epi32(_mm256_div_pd(py, _mm256_set1_pd(c.csy)));
    let cx = _mm_min_epi32(_mm_max_epi32(cx, zero), _mm_set1_epi32(c.ncx - 1));
    let cy = _mm_min_epi32(_mm_max_epi32(cy, zero), _mm_set1_epi32(c.ncy - 1));
    let cell = _mm_add_epi32(_mm_mullo_epi32(cx, _mm_set1_epi32(c.ncy)), cy);
    // SAFETY: every cell index is clamped into the grid, whose words `quiet` holds.
    let word = _mm_i32gather_epi32::<4>(c.quiet.as_ptr(), _mm_srli_epi32::<4>(cell));
    // the cell's two bits, as in `drift8`
    let shift = _mm_slli_epi32::<1>(_mm_and_si128(cell, _mm_set1_epi32(15)));
    let q = _mm_srlv_epi32(word, shift);
    // the FAR bit of each lane as a byte (bytes 0, 4, 8, 12 of q >> 1 packed), CALM as the mask
    let bytes = _mm_setr_epi8(0, 4, 8, 12, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1);
    let far = _mm_and_si128(_mm_srli_epi32::<1>(q), _mm_set1_epi32(1));
    let f = _mm_shuffle_epi8(far, bytes);
    out.far[..4].copy_from_slice(&(_mm_cvtsi128_si32(f) as u32).to_le_bytes());
    let calm = _mm_and_si128(q, _mm_set1_epi32(CALM));
    ok & !(_mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(calm, zero))) as u8)
}

/// `drift8` or `drift4`, by `c.lanes`: the first `c.lanes` lanes of `out`.
///
/// # Safety
/// The CPU has the path's features (AVX-512F for 8 lanes, AVX2 for 4); `i + c.lanes` is at
/// most the length of every array of `p`, and no other task writes these indices.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn drift_plain(c: &Plain, p: &StatePtrs, i: usize, out: &mut Group) -> u8 {
    if c.lanes == 8 {
        drift8(c, p, i, out)
    } else {
        drift4(c, p, i, out)
    }
}

impl Drift<'_> {
    /// Moves every particle of `st`; returns the candidates of the membrane bounce-back in index
    /// order. The wall crossings are added to `crossings`, chunk by chunk in index order, up to
    /// and including a chunk that stopped on an error.
    pub(crate) fn run(&self, pool: &Pool, st: &mut State, crossings: &mut u64) -> Result<Drifted> {
        self.run_with(pool, st, crossings, |_, _| {}, |_, _| {})
    }

    /// The fused tail of a step: each chunk is kicked with the step's forces (the slots of
    /// `w`), drifted, and predicted for the next step (its records written, its slots cleared)
    /// while it is in cache. Per particle the operations of `Kick::apply`, [`Drift::run`] and
    /// `predict`, in that order, so the same bits as the three passes.
    pub(crate) fn run_tail(
        &self,
        pool: &Pool,
        st: &mut State,
        crossings: &mut u64,
        (kick, pred): (&Kick, &Predictor),
        w: &mut Work,
    ) -> Result<Drifted> {
        let n = st.len();
        // the slots hold the step's forces (and the records have the state's length)
        assert!(
            w.f.len() == n,
            "the workspace holds {} slots for {n} particles",
            w.f.len()
        );
        let wp = w.ptrs();
        self.run_with(
            pool,
            st,
            crossings,
            // SAFETY: the chunks are disjoint index ranges below n, of the state and of the
            // workspace (n particles); a chunk's slots are read by its kick before its
            // predictor clears them, in the same task.
            |p, r| unsafe { kick.range(p, wp.f.slice(r.clone()), r) },
            |p, r| unsafe { pred.range_at(p, &wp, r) },
        )
    }

    /// [`Drift::run`] with `before` called on each chunk's pointers and index range before
    /// the chunk drifts, and `after` once it has drifted (not where the chunk stopped on an
    /// error): the engine's fused step tail, which kicks a chunk, drifts it and predicts it
    /// while it is in cache (the same operations per particle as the three passes).
    pub(crate) fn run_with<B, A>(
        &self,
        pool: &Pool,
        st: &mut State,
        crossings: &mut u64,
        before: B,
        after: A,
    ) -> Result<Drifted>
    where
        B: Fn(&StatePtrs, std::ops::Range<usize>) + Sync,
        A: Fn(&StatePtrs, std::ops::Range<usize>) + Sync,
    {
        let Drift {
            dt,
            half_dt2_m,
            max_disp2,
            step,
            domain,
            walls,
            has_walls,
            wall_velocity,
            bouncer,
            far,
            path,
        } = *self;
        let (ly, periodic_y) = (domain.ly, domain.periodic_y);
        let bouncing = bouncer.is_active();
        let n = st.len();
        let p = StatePtrs::new(st);
        let ids = &st.id;
        // the rebuild test's first pass, chunk by chunk once a chunk has drifted (its
        // references are read only; its positions are this chunk's to read)
        let refs = st.x_ref.len() == n && st.y_ref.len() == n;
        let (xr, yr) = (&st.x_ref, &st.y_ref);
        let vector_reach = path == SimdPath::Avx512 && path.supported();
        let reach_of = |r: std::ops::Range<usize>| {
            // SAFETY: r lies in the running chunk, which no other task touches.
            let (x, y) = unsafe { (&*p.x.slice(r.clone()), &*p.y.slice(r.clone())) };
            let pos = Pos4 {
                x,
                y,
                xr: &xr[r.clone()],
                yr: &yr[r],
            };
            Reach::of(pos, domain, vector_reach)
        };
        // the vector drift's constants, where the path has one and the CPU has the path
        #[cfg(target_arch = "x86_64")]
        let plain = {
            let lanes = match path {
                SimdPath::Avx512 => 8,
                SimdPath::Avx2 => 4,
                SimdPath::Scalar => 0,
            };
            let vector = lanes > 0 && path.supported();
            // a walled channel (its flags at hand) or a periodic box without walls
            let open = !has_walls && periodic_y;
            (vector && (open || (has_walls && !periodic_y && far.is_some()))).then(|| {
                let (csx, csy, ncx, ncy) = walls.quiet_grid();
                Plain {
                    dt,
                    half_dt2_m,
                    max_disp2,
                    lx: domain.lx,
                    ly,
                    csx,
                    csy,
                    ncx: ncx as i32,
                    ncy: ncy as i32,
                    quiet: walls.quiet(),
                    lanes,
                    open,
                }
            })
        };
        #[cfg(not(target_arch = "x86_64"))]
        let _ = path;
        let results: Vec<ChunkResult> = pool.map(pass_chunks(n), |c| {
            let mut crossed = 0u64;
            let mut near = Vec::new();
            let range = pass_chunk(c, n);
            before(&p, range.clone());
            // one particle the scalar way: None, or the error that stops the chunk
            let scalar = |i: usize,
                          crossed: &mut u64,
                          near: &mut Vec<Candidate>|
             -> Option<Error> {
                // SAFETY: chunks are disjoint index ranges.
                unsafe {
                    let (x, y, vx, vy) = (p.x.at(i), p.y.at(i), p.vx.at(i), p.vy.at(i));
                    let (w, fx, fy, tq) = (p.spin.at(i), p.fx.at(i), p.fy.at(i), p.torque.at(i));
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
                        return Some(Error::BlowUp {
                            step: step + 1,
                            id: ids[i],
                            message: msg,
                        });
                    }
                    let mut nx = *x + ddx;
                    let mut ny = *y + ddy;
                    let mut mirrored = false;
                    // the wall cell of the drifted position, reused by the fluid-region test
                    // below when neither the mirror nor the wrap moved the particle
                    let cell = if has_walls || !periodic_y {
                        walls.cell_of(nx, ny)
                    } else {
                        0
                    };
                    if has_walls {
                        let reversed = Reversed {
                            vx: &mut *vx,
                            vy: &mut *vy,
                            spin: &mut *w,
                            fx: &mut *fx,
                            fy: &mut *fy,
                            torque: &mut *tq,
                        };
                        match walls.cross_in(cell, wall_velocity, nx, ny, reversed) {
                            Crossing::Fluid => {}
                            Crossing::Mirrored(mx, my) => {
                                (nx, ny) = (mx, my);
                                *crossed += 1;
                                mirrored = true;
                            }
                            Crossing::StillInside(nx, ny) => {
                                *crossed += 1;
                                return Some(Error::BlowUp {
                                    step: step + 1,
                                    id: ids[i],
                                    message: format!(
                                        "still inside a wall at ({nx}, {ny}) after mirroring"
                                    ),
                                });
                            }
                        }
                    }
                    let (sx, sy) = domain.shift_back(nx, ny);
                    let moved =
                        mirrored || sx.to_bits() != nx.to_bits() || sy.to_bits() != ny.to_bits();
                    let (nx, ny) = (sx, sy);
                    if !periodic_y
                        && (!(-1.0..=ly + 1.0).contains(&ny)
                            || walls.is_solid(if moved { walls.cell_of(nx, ny) } else { cell }))
                    {
                        return Some(Error::BlowUp {
                            step: step + 1,
                            id: ids[i],
                            message: format!("left the fluid region, now at ({nx}, {ny})"),
                        });
                    }
                    // guard the wrap against round-off to exactly lx
                    let (x1, y1) = (domain.seam_x(nx), ny);
                    if let (true, Some(far)) = (has_walls, far) {
                        // SAFETY: chunks are disjoint index ranges; far has n entries.
                        *far.at(i) = walls.is_far(x1, y1) as u8;
                    }
                    let nx = x1;
                    if bouncing && (mirrored || bouncer.near(nx, ny)) {
                        near.push(Candidate {
                            index: i as u32,
                            x0: *x,
                            y0: *y,
                        });
                    }
                    *x = nx;
                    *y = ny;
                }
                None
            };
            let mut i = range.start;
            while i < range.end {
                // a group of `lanes` particles the vector way; those of its lanes that are not
                // the plain case go through the scalar code, in index order
                #[cfg(target_arch = "x86_64")]
                if let Some(q) = &plain {
                    let w = q.lanes;
                    if i + w <= range.end {
                        let mut g = Group::default();
                        // SAFETY: `plain` is set only on a vector path the CPU has, with its
                        // lane count; i..i + w lies in this chunk, whose indices no other chunk
                        // touches.
                        let mask = unsafe { drift_plain(q, &p, i, &mut g) };
                        if u32::from(mask) == (1u32 << w) - 1 && !bouncing {
                            // all plain, no membrane to bounce off: the group at once
                            // SAFETY: as above; far has n entries.
                            unsafe {
                                p.x.slice(i..i + w).copy_from_slice(&g.x[..w]);
                                p.y.slice(i..i + w).copy_from_slice(&g.y[..w]);
                                if let Some(far) = far {
                                    far.slice(i..i + w).copy_from_slice(&g.far[..w]);
                                }
                            }
                            i += w;
                            continue;
                        }
                        for l in 0..w {
                            let k = i + l;
                            if mask >> l & 1 == 0 {
                                if let Some(e) = scalar(k, &mut crossed, &mut near) {
                                    return (crossed, Some(e), near, Reach::NONE);
                                }
                                continue;
                            }
                            // SAFETY: as above; far has n entries.
                            unsafe {
                                if bouncing && bouncer.near(g.x[l], g.y[l]) {
                                    near.push(Candidate {
                                        index: k as u32,
                                        x0: *p.x.at(k),
                                        y0: *p.y.at(k),
                                    });
                                }
                                *p.x.at(k) = g.x[l];
                                *p.y.at(k) = g.y[l];
                                if let Some(far) = far {
                                    *far.at(k) = g.far[l];
                                }
                            }
                        }
                        i += w;
                        continue;
                    }
                }
                if let Some(e) = scalar(i, &mut crossed, &mut near) {
                    return (crossed, Some(e), near, Reach::NONE);
                }
                i += 1;
            }
            // every particle of the chunk but the candidates (in index order), which the
            // bounce-back may still move
            let mut reach = Reach::NONE;
            if refs {
                let mut from = range.start;
                for c in &near {
                    reach = reach.join(reach_of(from..c.index as usize));
                    from = c.index as usize + 1;
                }
                reach = reach.join(reach_of(from..range.end));
            }
            after(&p, range);
            (crossed, None, near, reach)
        });
        let mut candidates = Vec::new();
        let mut reach = Reach::NONE;
        for (c, err, near, q) in results {
            *crossings += c;
            if let Some(e) = err {
                return Err(e);
            }
            candidates.extend(near);
            reach = reach.join(q);
        }
        Ok((candidates, refs.then_some(reach)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Model;
    use crate::pairs::{simd_path, SimdPath};

    /// Appends a particle at (x, y) with random velocities of size `kick`, spin, forces and
    /// torque, identifier its index.
    fn push_particle(st: &mut State, x: f64, y: f64, kick: f64, rnd: &mut impl FnMut() -> f64) {
        st.x.push(x);
        st.y.push(y);
        for v in [&mut st.vx, &mut st.vy] {
            v.push(kick * (rnd() - 0.5));
        }
        st.spin.push(rnd() - 0.5);
        st.fx.push(50.0 * (rnd() - 0.5));
        st.fy.push(50.0 * (rnd() - 0.5));
        st.torque.push(rnd() - 0.5);
        st.id.push(st.id.len() as u32);
        st.kind.push(0);
    }

    /// A constriction's walls and a state of particles spread over the channel, some close to
    /// the walls, to the periodic seam and to the wall cells' edges, with steps from nothing to
    /// beyond the walls.
    fn channel(n: usize, kick: f64) -> (Walls, Domain, State) {
        let polylines = crate::testing::paper_constriction();
        let model = Model::paper_fluid(300.0, 40.0, false, polylines);
        let grid = crate::neighbors::cells::Grid::new(&model);
        let walls = Walls::of_model(&model, grid.ncx, grid.ncy);
        let mut rnd = crate::testing::uniform(7);
        let mut st = State::default();
        while st.len() < n {
            let (x, y) = (rnd() * 300.0, rnd() * 40.0);
            if walls.contains(x, y) {
                continue;
            }
            // runs of particles in one place, as in cell order; every fifth run at the seam
            let x = if st.len() % 80 < 16 {
                300.0 + 0.2 * rnd() - 0.1
            } else {
                x
            };
            push_particle(&mut st, x.rem_euclid(300.0), y, kick, &mut rnd);
        }
        // reference positions a little away (a list rebuilt a few steps ago), some across the
        // seam, so that the rebuild test's first pass has something to measure
        for k in 0..st.len() {
            let (u, w) = (rnd() - 0.5, rnd() - 0.5);
            st.x_ref.push((st.x[k] + 0.4 * u).rem_euclid(300.0));
            st.y_ref.push(st.y[k] + 0.4 * w);
        }
        (walls, Domain::of(&model), st)
    }

    fn drift(
        walls: &Walls,
        domain: Domain,
        st: &mut State,
        path: SimdPath,
    ) -> Result<(u64, Vec<u8>, Drifted)> {
        let has_walls = !walls.quiet().is_empty() && !domain.periodic_y;
        let mut far = vec![7u8; st.len()];
        let bouncer = Bouncer::default();
        let d = Drift {
            dt: 0.005,
            half_dt2_m: 0.5 * 0.005 * 0.005,
            max_disp2: 0.25 * 0.25,
            step: 3,
            domain,
            walls,
            has_walls,
            wall_velocity: &[[0.0, 0.0], [0.0, 0.0]],
            bouncer: &bouncer,
            far: has_walls.then_some(SyncPtr(far.as_mut_ptr())),
            path,
        };
        let mut crossings = 0;
        let pool = Pool::new(2).unwrap();
        let drifted = d.run(&pool, st, &mut crossings)?;
        Ok((crossings, far, drifted))
    }

    /// The vector paths this CPU has and the environment allows.
    fn vector_paths() -> Vec<SimdPath> {
        [SimdPath::Avx2, SimdPath::Avx512]
            .into_iter()
            .filter(|p| p.supported() && *p <= simd_path())
            .collect()
    }

    /// The vector path changes no bit: positions, reversed velocities, forces and spins of the
    /// particles that crossed a wall, the far flags, the crossing count and the error of a
    /// step beyond the limit are those of the scalar code, on every vector path the CPU has.
    #[test]
    fn the_vector_drift_is_the_scalar_one() {
        let paths = vector_paths();
        if paths.is_empty() {
            eprintln!("no vector path on this CPU (or forced scalar): nothing to compare");
        }
        for kick in [0.0, 4.0, 40.0, 90.0] {
            for &path in &paths {
                let (walls, domain, st) = channel(20_000, kick);
                let (mut a, mut b) = (st.clone(), st);
                let ra = drift(&walls, domain, &mut a, SimdPath::Scalar);
                let rb = drift(&walls, domain, &mut b, path);
                match (ra, rb) {
                    (Ok((ca, fa, (_, qa))), Ok((cb, fb, (_, qb)))) => {
                        assert_eq!(ca, cb, "crossings, kick {kick}, {path:?}");
                        assert_eq!(fa, fb, "far flags, kick {kick}, {path:?}");
                        // the first pass of the rebuild test, as it goes, is the whole
                        // state's (no membrane here, so no candidate is left out)
                        let whole = Reach::of(Pos4::of(&a, 0..a.len()), domain, false);
                        assert_eq!(qa, Some(whole), "kick {kick}");
                        assert_eq!(qb, Some(whole), "kick {kick}, {path:?}");
                        assert!(whole.m > 0.01 && whole.r[0] < -0.1 && whole.r[1] > 0.1);
                        assert!(fa.iter().all(|&f| f <= 1));
                        if kick == 4.0 {
                            assert!(ca > 0, "some particles cross a wall");
                        }
                    }
                    (Err(ea), Err(eb)) => {
                        assert_eq!(ea, eb);
                        assert!(kick >= 90.0, "only the largest kick blows up: {ea:?}");
                        continue;
                    }
                    (ra, rb) => panic!("kick {kick}: {ra:?} against {rb:?}"),
                }
                for (u, v) in [
                    (&a.x, &b.x),
                    (&a.y, &b.y),
                    (&a.vx, &b.vx),
                    (&a.vy, &b.vy),
                    (&a.spin, &b.spin),
                    (&a.fx, &b.fx),
                    (&a.fy, &b.fy),
                    (&a.torque, &b.torque),
                ] {
                    assert!(
                        u.iter().zip(v).all(|(p, q)| p.to_bits() == q.to_bits()),
                        "kick {kick}, {path:?}"
                    );
                }
            }
        }
    }

    /// The same in a box periodic along x and y without walls (the vector drift's open case):
    /// particles at both seams, steps from nothing to beyond the limit.
    #[test]
    fn the_vector_drift_is_the_scalar_one_in_a_periodic_box() {
        let paths = vector_paths();
        let model = Model::paper_fluid(60.0, 20.0, true, Vec::new());
        let grid = crate::neighbors::cells::Grid::new(&model);
        let walls = Walls::new(&[], 60.0, 20.0, grid.ncx, grid.ncy, 1.0, 1.0);
        let domain = Domain::of(&model);
        assert!(domain.periodic_y);
        for kick in [0.0, 4.0, 40.0, 90.0] {
            let mut rnd = crate::testing::uniform(5);
            let mut st = State::default();
            for k in 0..6000u32 {
                // runs of particles at the x seam, at the y seam, and anywhere
                let (u, w, d) = (rnd(), rnd(), 0.2 * rnd() - 0.1);
                let (x, y) = match k % 60 {
                    0..=11 => ((60.0 + d).rem_euclid(60.0), 20.0 * w),
                    12..=23 => (60.0 * u, (20.0 + d).rem_euclid(20.0)),
                    _ => (60.0 * u, 20.0 * w),
                };
                push_particle(&mut st, x, y, kick, &mut rnd);
            }
            for &path in &paths {
                let (mut a, mut b) = (st.clone(), st.clone());
                let ra = drift(&walls, domain, &mut a, SimdPath::Scalar);
                let rb = drift(&walls, domain, &mut b, path);
                match (ra, rb) {
                    (Ok((ca, _, (_, qa))), Ok((cb, _, (_, qb)))) => {
                        assert_eq!((ca, cb), (0, 0));
                        // no reference positions here: no first pass
                        assert_eq!((qa, qb), (None, None));
                    }
                    (Err(ea), Err(eb)) => {
                        assert_eq!(ea, eb);
                        assert!(kick >= 90.0, "only the largest kick blows up: {ea:?}");
                        continue;
                    }
                    (ra, rb) => panic!("kick {kick}: {ra:?} against {rb:?}"),
                }
                for (u, v) in [(&a.x, &b.x), (&a.y, &b.y)] {
                    assert!(
                        u.iter().zip(v).all(|(p, q)| p.to_bits() == q.to_bits()),
                        "kick {kick}, {path:?}"
                    );
                }
                let wrapped =
                    a.x.iter()
                        .zip(&st.x)
                        .filter(|(p, q)| (*p - *q).abs() > 1.0)
                        .count();
                if kick == 4.0 {
                    assert!(wrapped > 0, "some particles wrap along x");
                }
                assert!(a.x.iter().all(|&x| (0.0..60.0).contains(&x)));
                assert!(a.y.iter().all(|&y| (0.0..20.0).contains(&y)));
            }
        }
    }
}
