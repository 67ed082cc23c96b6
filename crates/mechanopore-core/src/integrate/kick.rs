//! The second half-kick, v ← v + ½ Δt (F + F')/m and ω ← ω + ½ Δt (τ + τ')/I (physics.md §3),
//! and the store of the new forces F', τ' into the state, in the same pass (the workspace's slots
//! are in the state's order: no scatter). Where the wall pass left the body force of the
//! particles far from every wall out of their slots, the kick adds it first
//! ([`Kick::with_body`]); in a box without walls, where a step has no wall pass, it adds it to
//! every particle ([`Kick::with_body_everywhere`]).

use std::ops::Range;

use super::StatePtrs;
use crate::model::Model;
use crate::neighbors::work::{Slot, Work};
use crate::parallel::{pass_chunk, pass_chunks, Pool, SyncPtr};
use crate::state::State;

/// The constants of the half-kick.
pub(crate) struct Kick {
    half_dt: f64,
    inv_m: f64,
    inv_i: f64,
    spin_on: bool,
    /// The body force the force evaluation left to the kick, and to which particles.
    body: Body,
}

/// Which particles' body force the kick adds to their new force (the force evaluation left it
/// out of their slots).
#[derive(Clone, Copy)]
enum Body {
    /// None: every slot holds its whole force.
    None,
    /// The particles flagged 1 (far from every wall), [`Kick::with_body`].
    Far(SyncPtr<u8>, [f64; 2]),
    /// Every particle, [`Kick::with_body_everywhere`].
    All([f64; 2]),
}

impl Kick {
    pub(crate) fn of(model: &Model) -> Kick {
        Kick {
            half_dt: 0.5 * model.dt,
            inv_m: 1.0 / model.mass,
            inv_i: 1.0 / model.inertia,
            spin_on: model.spin,
            body: Body::None,
        }
    }

    /// The kick that first adds the body force `bf` to the new force of every particle flagged
    /// 1 in `far` (as `Slot::add` would: the same additions, + 0.0 to the torque), for a force
    /// evaluation whose wall pass left those particles' slots alone. `far` stays valid (and
    /// is not written) for the indices a chunk kicks while it kicks them.
    pub(crate) fn with_body(self, far: SyncPtr<u8>, bf: [f64; 2]) -> Kick {
        Kick {
            body: Body::Far(far, bf),
            ..self
        }
    }

    /// The kick that first adds the body force `bf` to the new force of every particle (as
    /// `Slot::add` would: the same additions, + 0.0 to the torque), for a force evaluation that
    /// had no wall pass (a box without walls).
    pub(crate) fn with_body_everywhere(self, bf: [f64; 2]) -> Kick {
        Kick {
            body: Body::All(bf),
            ..self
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
        let (vx, vy, spin, fx, fy, tq) = (
            p.vx.slice(r.clone()),
            p.vy.slice(r.clone()),
            p.spin.slice(r.clone()),
            p.fx.slice(r.clone()),
            p.fy.slice(r.clone()),
            p.torque.slice(r.clone()),
        );
        let new = &new[..vx.len()];
        let arrays = (vx, vy, spin, fx, fy, tq);
        match self.body {
            Body::Far(far, bf) => {
                // SAFETY: as the arrays above (the caller's contract, `with_body`).
                let far = far.slice(r);
                self.each(arrays, |k| {
                    let [a, b, c, _] = new[k].0;
                    if far[k] != 0 {
                        (a + bf[0], b + bf[1], c + 0.0)
                    } else {
                        (a, b, c)
                    }
                });
            }
            Body::All(bf) => self.each(arrays, |k| {
                let [a, b, c, _] = new[k].0;
                (a + bf[0], b + bf[1], c + 0.0)
            }),
            Body::None => self.each(arrays, |k| {
                let [a, b, c, _] = new[k].0;
                (a, b, c)
            }),
        }
    }

    /// The half-kick of every particle k of the slices with its new force and torque `new(k)`.
    #[inline(always)]
    #[allow(clippy::type_complexity)]
    fn each(
        &self,
        (vx, vy, spin, fx, fy, tq): (
            &mut [f64],
            &mut [f64],
            &mut [f64],
            &mut [f64],
            &mut [f64],
            &mut [f64],
        ),
        new: impl Fn(usize) -> (f64, f64, f64),
    ) {
        let Kick {
            half_dt,
            inv_m,
            inv_i,
            spin_on,
            ..
        } = *self;
        let n = vx.len();
        let (vy, spin, fx, fy, tq) = (
            &mut vy[..n],
            &mut spin[..n],
            &mut fx[..n],
            &mut fy[..n],
            &mut tq[..n],
        );
        for k in 0..n {
            let (nfx, nfy, ntq) = new(k);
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
