//! The second half-kick, v ← v + ½ Δt (F + F')/m and ω ← ω + ½ Δt (τ + τ')/I (physics.md §3),
//! and the store of the new forces (the working arrays are in the state's order: no scatter).
//! The new forces are stored by swapping the state's force arrays with the workspace's, not by
//! copying: the workspace's arrays are dead until the next predictor, which zero-fills them.

use super::StatePtrs;
use crate::model::Model;
use crate::neighbors::work::Work;
use crate::parallel::{chunk, chunks, Pool};
use crate::state::State;

/// The constants of the half-kick.
pub(crate) struct Kick {
    half_dt: f64,
    inv_m: f64,
    inv_i: f64,
    spin_on: bool,
}

impl Kick {
    pub(crate) fn of(model: &Model) -> Kick {
        Kick {
            half_dt: 0.5 * model.dt,
            inv_m: 1.0 / model.mass,
            inv_i: 1.0 / model.inertia,
            spin_on: model.spin,
        }
    }

    /// Second half-kick with the new forces `w` (the state's order), and stores them in `st`.
    pub(crate) fn apply(&self, pool: &Pool, st: &mut State, w: &mut Work) {
        let n = st.len();
        let Kick {
            half_dt,
            inv_m,
            inv_i,
            spin_on,
        } = *self;
        let p = StatePtrs::new(st);
        pool.for_each(chunks(n), |c| {
            let r = chunk(c, n);
            // SAFETY: chunks are disjoint ranges of indices.
            let (vx, vy, spin, fx, fy, tq) = unsafe {
                (
                    p.vx.slice(r.clone()),
                    p.vy.slice(r.clone()),
                    p.spin.slice(r.clone()),
                    p.fx.slice(r.clone()),
                    p.fy.slice(r.clone()),
                    p.torque.slice(r.clone()),
                )
            };
            let (wfx, wfy, wtq) = (&w.fx[r.clone()], &w.fy[r.clone()], &w.tq[r]);
            for k in 0..vx.len() {
                vx[k] += half_dt * (fx[k] + wfx[k]) * inv_m;
                vy[k] += half_dt * (fy[k] + wfy[k]) * inv_m;
            }
            if spin_on {
                for k in 0..spin.len() {
                    spin[k] += half_dt * (tq[k] + wtq[k]) * inv_i;
                }
            }
        });
        store_forces(st, w, spin_on);
    }
}

/// Stores the forces `w` in `st` (the torque is 0 without spin) by swapping the arrays, not
/// copying them: the workspace then holds the old forces, which nothing reads (the next
/// predictor zero-fills it).
pub(crate) fn store_forces(st: &mut State, w: &mut Work, spin_on: bool) {
    debug_assert!(st.fx.len() == w.fx.len() && st.fy.len() == w.fy.len());
    std::mem::swap(&mut st.fx, &mut w.fx);
    std::mem::swap(&mut st.fy, &mut w.fy);
    if spin_on {
        std::mem::swap(&mut st.torque, &mut w.tq);
    } else {
        st.torque.fill(0.0);
    }
}
