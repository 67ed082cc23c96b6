//! The second half-kick, v ← v + ½ Δt (F + F')/m and ω ← ω + ½ Δt (τ + τ')/I (physics.md §3),
//! and the store of the new forces F', τ' into the state, in the same pass (the workspace's slots
//! are in the state's order: no scatter).

use std::ops::Range;

use super::StatePtrs;
use crate::model::Model;
use crate::neighbors::work::{Slot, Work};
use crate::parallel::{pass_chunk, pass_chunks, Pool};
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
    pub(crate) fn apply(&self, pool: &Pool, st: &mut State, w: &Work) {
        let n = st.len();
        assert!(w.f.len() >= n);
        let p = StatePtrs::new(st);
        pool.for_each(pass_chunks(n), |c| {
            let r = pass_chunk(c, n);
            // SAFETY: chunks are disjoint ranges of indices below n.
            unsafe { self.range(&p, &w.f[r.clone()], r) };
        });
    }

    /// The half-kick of the particles `r`, with their new forces `new` (one slot each).
    ///
    /// # Safety
    /// `p` points to a state of at least `r.end` particles, whose indices `r` no other task
    /// touches meanwhile.
    #[inline]
    pub(crate) unsafe fn range(&self, p: &StatePtrs, new: &[Slot], r: Range<usize>) {
        let Kick {
            half_dt,
            inv_m,
            inv_i,
            spin_on,
        } = *self;
        let (vx, vy, spin, fx, fy, tq) = (
            p.vx.slice(r.clone()),
            p.vy.slice(r.clone()),
            p.spin.slice(r.clone()),
            p.fx.slice(r.clone()),
            p.fy.slice(r.clone()),
            p.torque.slice(r.clone()),
        );
        let new = &new[..vx.len()];
        for k in 0..vx.len() {
            let [nfx, nfy, ntq, _] = new[k].0;
            vx[k] += half_dt * (fx[k] + nfx) * inv_m;
            vy[k] += half_dt * (fy[k] + nfy) * inv_m;
            fx[k] = nfx;
            fy[k] = nfy;
            if spin_on {
                spin[k] += half_dt * (tq[k] + ntq) * inv_i;
            }
            tq[k] = if spin_on { ntq } else { 0.0 };
        }
    }
}

/// Stores the forces `w` in `st` (the torque is 0 without spin), into the state's own arrays:
/// new ones would leave the old ones with the allocator (24 B per particle of the process,
/// which `mechanopore bench --sizes` saw).
pub(crate) fn store_forces(st: &mut State, w: &Work, spin_on: bool) {
    let n = w.f.len();
    for a in [&mut st.fx, &mut st.fy, &mut st.torque] {
        a.resize(n, 0.0);
    }
    for (k, s) in w.f.iter().enumerate() {
        st.fx[k] = s.0[0];
        st.fy[k] = s.0[1];
        st.torque[k] = if spin_on { s.0[2] } else { 0.0 };
    }
}
