//! Integration: one step of the modified velocity-Verlet scheme (Groot & Warren 1997;
//! physics.md §3):
//!
//! ```text
//! r ← r + Δt v + ½ Δt² F/m             (then x-periodicity and the wall-crossing rule, §4.5)
//! ṽ = v + λ Δt F/m,   ω̃ = ω + λ Δt τ/I
//! F', τ' = forces(r, ṽ, ω̃, noise of this step)
//! v ← v + ½ Δt (F + F')/m,   ω ← ω + ½ Δt (τ + τ')/I
//! ```
//!
//! `drift.rs` is the first line, `predict.rs` the second, `kick.rs` the last; the engine runs the
//! forces between them.

#[allow(unsafe_code)]
pub(crate) mod drift;
#[allow(unsafe_code)]
pub(crate) mod kick;
#[allow(unsafe_code)]
pub(crate) mod predict;

use crate::parallel::SyncPtr;
use crate::state::State;

/// Raw pointers to the per-particle arrays of a [`State`], for the chunks of the drift and the
/// kick (each writes its own indices).
#[derive(Clone, Copy)]
pub(crate) struct StatePtrs {
    pub x: SyncPtr<f64>,
    pub y: SyncPtr<f64>,
    pub vx: SyncPtr<f64>,
    pub vy: SyncPtr<f64>,
    pub spin: SyncPtr<f64>,
    pub fx: SyncPtr<f64>,
    pub fy: SyncPtr<f64>,
    pub torque: SyncPtr<f64>,
    pub id: SyncPtr<u32>,
    pub kind: SyncPtr<u8>,
}

impl StatePtrs {
    /// Pointers to the arrays of `st` (valid while its arrays are not resized).
    pub(crate) fn new(st: &mut State) -> StatePtrs {
        StatePtrs {
            x: SyncPtr(st.x.as_mut_ptr()),
            y: SyncPtr(st.y.as_mut_ptr()),
            vx: SyncPtr(st.vx.as_mut_ptr()),
            vy: SyncPtr(st.vy.as_mut_ptr()),
            spin: SyncPtr(st.spin.as_mut_ptr()),
            fx: SyncPtr(st.fx.as_mut_ptr()),
            fy: SyncPtr(st.fy.as_mut_ptr()),
            torque: SyncPtr(st.torque.as_mut_ptr()),
            id: SyncPtr(st.id.as_mut_ptr()),
            kind: SyncPtr(st.kind.as_mut_ptr()),
        }
    }
}
