//! The drift of the modified velocity-Verlet step, r ← r + Δt v + ½ Δt² F/m (physics.md §3), in
//! parallel chunks of particles, with what happens to each moved particle: the blow-up guard
//! (a step longer than a quarter of the smallest cutoff stops the run), the wall-crossing rule
//! (`walls/crossing.rs`, §4.5), the periodic wrap (`domain.rs`) and, for impermeable membranes,
//! the candidates of the bounce-back (§5.5), which the engine resolves after the drift. With
//! walls it also records, per particle, whether the wall cell of its new position has no
//! candidate segment (`far`): the wall force of such a particle is the body force alone, which
//! `forces/wall.rs` then adds without the wall search.

use super::StatePtrs;
use crate::domain::Domain;
use crate::error::{Error, Result};
use crate::membranes::bounce::{Bouncer, Candidate};
use crate::parallel::{chunk, chunks, Pool, SyncPtr};
use crate::state::State;
use crate::walls::crossing::{Crossing, Reversed};
use crate::walls::Walls;

/// What one chunk of the drift did: wall crossings, the error that stopped it, the particles
/// near an impermeable ring (in index order).
type ChunkResult = (u64, Option<Error>, Vec<Candidate>);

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
    /// With walls: one flag per particle, set to 1 where the wall cell of the new position has
    /// no candidate segment (`Walls::has_candidates`), else 0 (valid only if the drift succeeds).
    pub far: Option<SyncPtr<u8>>,
}

impl Drift<'_> {
    /// Moves every particle of `st`; returns the candidates of the membrane bounce-back in index
    /// order. The wall crossings are added to `crossings`, chunk by chunk in index order, up to
    /// and including a chunk that stopped on an error.
    pub(crate) fn run(
        &self,
        pool: &Pool,
        st: &mut State,
        crossings: &mut u64,
    ) -> Result<Vec<Candidate>> {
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
        } = *self;
        let (ly, periodic_y) = (domain.ly, domain.periodic_y);
        let bouncing = bouncer.is_active();
        let n = st.len();
        let p = StatePtrs::new(st);
        let ids = &st.id;
        let results: Vec<ChunkResult> = pool.map(chunks(n), |c| {
            let mut crossed = 0u64;
            let mut near = Vec::new();
            for i in chunk(c, n) {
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
                    let (x0, y0) = (nx, ny);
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
                    let (sx, sy) = domain.shift_back(nx, ny);
                    let moved =
                        mirrored || sx.to_bits() != nx.to_bits() || sy.to_bits() != ny.to_bits();
                    let (nx, ny) = (sx, sy);
                    if !periodic_y
                        && (!(-1.0..=ly + 1.0).contains(&ny)
                            || walls.is_solid(if moved { walls.cell_of(nx, ny) } else { cell }))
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
                    let (x1, y1) = (domain.seam_x(nx), ny);
                    if let (true, Some(far)) = (has_walls, far) {
                        let same = !mirrored
                            && x1.to_bits() == x0.to_bits()
                            && y1.to_bits() == y0.to_bits();
                        let cell = if same { cell } else { walls.cell_of(x1, y1) };
                        // SAFETY: chunks are disjoint index ranges; far has n entries.
                        *far.at(i) = !walls.has_candidates(cell) as u8;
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
            }
            (crossed, None, near)
        });
        let mut candidates = Vec::new();
        for (c, err, near) in results {
            *crossings += c;
            if let Some(e) = err {
                return Err(e);
            }
            candidates.extend(near);
        }
        Ok(candidates)
    }
}
