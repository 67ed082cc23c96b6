//! The predictor of the modified velocity-Verlet step (physics.md §3): the forces of a step are
//! evaluated at predicted velocities ṽ = v + λ Δt F/m, ω̃ = ω + λ Δt τ/I, gathered here with the
//! forces' working arrays, in the state's own order (no gather: the state is in cell order).

use std::ops::Range;

use super::StatePtrs;
use crate::model::Model;
use crate::neighbors::work::{tag, Slot, Work, WorkPtrs};
use crate::parallel::{pass_chunk, pass_chunks, Pool};
use crate::state::State;

/// The predictor's constants: λΔt/m, λΔt/I, and whether particles spin.
#[derive(Clone, Copy)]
pub(crate) struct Predictor {
    km: f64,
    ki: f64,
    spin_on: bool,
}

impl Predictor {
    /// The predictor of `model` with `lambda_dt` = λΔt (0 evaluates at the velocities).
    pub(crate) fn of(model: &Model, lambda_dt: f64) -> Predictor {
        Predictor {
            km: lambda_dt / model.mass,
            ki: lambda_dt / model.inertia,
            spin_on: model.spin,
        }
    }

    /// The records of the particles `r` from their velocities and forces (`src`: vx, vy,
    /// spin, fx, fy, torque, each the slice of `r`) and their identifiers and kinds (`tags`,
    /// the slices of `r`), and zero force slots.
    ///
    /// # Safety
    /// `w` points to a workspace resized to at least `r.end` particles, and no other task
    /// touches the records or slots of `r` meanwhile.
    pub(crate) unsafe fn range(
        &self,
        src: [&[f64]; 6],
        tags: (&[u32], &[u8]),
        w: &WorkPtrs,
        r: Range<usize>,
    ) {
        let Predictor { km, ki, spin_on } = *self;
        let (v, f) = (w.v.slice(r.clone()), w.f.slice(r));
        let [svx, svy, sw, sfx, sfy, stq] = src;
        let recs = v.iter_mut().zip(tags.0.iter().zip(tags.1));
        let lin = svx.iter().zip(sfx).zip(svy.iter().zip(sfy));
        // two loops, so that neither branches per particle
        if spin_on {
            for ((rec, ((vx, fx), (vy, fy))), (w, tq)) in recs.zip(lin).zip(sw.iter().zip(stq)) {
                let (r, (&id, &kind)) = rec;
                r.0 = [vx + km * fx, vy + km * fy, w + ki * tq, tag(id, kind)];
            }
        } else {
            for ((r, (&id, &kind)), ((vx, fx), (vy, fy))) in recs.zip(lin) {
                r.0 = [vx + km * fx, vy + km * fy, 0.0, tag(id, kind)];
            }
        }
        f.fill(Slot::default());
    }

    /// The record of particle `i` again, from the state (after the bounce-back moved it), and
    /// a zero slot.
    pub(crate) fn again(&self, st: &State, w: &mut Work, i: usize) {
        assert!(i < st.len() && w.f.len() >= st.len());
        let src = [&st.vx, &st.vy, &st.spin, &st.fx, &st.fy, &st.torque].map(|a| &a[i..i + 1]);
        let tags = (&st.id[i..i + 1], &st.kind[i..i + 1]);
        let wp = w.ptrs();
        // SAFETY: i is below the workspace's length (asserted), and w is borrowed mutably.
        unsafe { self.range(src, tags, &wp, i..i + 1) };
    }

    /// [`Predictor::range`] from the state's pointers (the fused tail of a step).
    ///
    /// # Safety
    /// As [`Predictor::range`]; `p` points to a state of at least `r.end` particles, whose
    /// indices `r` no other task touches meanwhile.
    pub(crate) unsafe fn range_at(&self, p: &StatePtrs, w: &WorkPtrs, r: Range<usize>) {
        let src = [p.vx, p.vy, p.spin, p.fx, p.fy, p.torque].map(|a| &*a.slice(r.clone()));
        let tags = (&*p.id.slice(r.clone()), &*p.kind.slice(r.clone()));
        self.range(src, tags, w, r);
    }
}

/// Fills `w` (the state's order) with the predicted velocities and spins (`lambda_dt` = λΔt; 0
/// evaluates at the velocities themselves; spins are 0 without spin) and zero forces.
pub(crate) fn predict(pool: &Pool, st: &State, model: &Model, lambda_dt: f64, w: &mut Work) {
    let n = st.len();
    w.resize(n);
    let pred = Predictor::of(model, lambda_dt);
    let wp = w.ptrs();
    pool.for_each(pass_chunks(n), |c| {
        let r = pass_chunk(c, n);
        let src = [&st.vx, &st.vy, &st.spin, &st.fx, &st.fy, &st.torque].map(|a| &a[r.clone()]);
        let tags = (&st.id[r.clone()], &st.kind[r.clone()]);
        // SAFETY: w has n particles; chunks are disjoint ranges of k, and of their records.
        unsafe { pred.range(src, tags, &wp, r) };
    });
}
