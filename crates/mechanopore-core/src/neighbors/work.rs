//! The working arrays of a force evaluation, in the state's own order (which is the cell order
//! of the last list rebuild): the predicted velocities and spins that the force loops read, the
//! forces and torques they add to, and the raw pointers through which parallel tasks write their
//! disjoint slots. Positions, identifiers and kinds are read from the state itself.

use crate::parallel::SyncPtr;

/// Doubles per vector register in the candidate scan (the padding of the list's neighbours).
pub(crate) const LANES: usize = 4;

/// Predicted velocities ṽ, ω̃ and the new forces, one entry per particle of the state.
#[derive(Debug, Default, Clone)]
pub(crate) struct Work {
    pub(crate) vx: Vec<f64>,
    pub(crate) vy: Vec<f64>,
    pub(crate) spin: Vec<f64>,
    pub(crate) fx: Vec<f64>,
    pub(crate) fy: Vec<f64>,
    pub(crate) tq: Vec<f64>,
}

impl Work {
    /// Bytes of the arrays' buffers (their capacities).
    pub(crate) fn heap_bytes(&self) -> usize {
        let v = [&self.vx, &self.vy, &self.spin, &self.fx, &self.fy, &self.tq];
        8 * v.iter().map(|a| a.capacity()).sum::<usize>()
    }

    /// The number of particles.
    pub(crate) fn len(&self) -> usize {
        self.vx.len()
    }

    /// Sizes every array for `n` particles.
    pub(crate) fn resize(&mut self, n: usize) {
        for v in [
            &mut self.vx,
            &mut self.vy,
            &mut self.spin,
            &mut self.fx,
            &mut self.fy,
            &mut self.tq,
        ] {
            v.resize(n, 0.0);
        }
    }
}

/// Raw pointers to every array of a [`Work`], for the predictor (chunks write disjoint slots).
#[derive(Clone, Copy)]
pub(crate) struct WorkPtrs {
    pub vx: SyncPtr<f64>,
    pub vy: SyncPtr<f64>,
    pub spin: SyncPtr<f64>,
    pub fx: SyncPtr<f64>,
    pub fy: SyncPtr<f64>,
    pub tq: SyncPtr<f64>,
}

/// Raw pointers to the force arrays of a [`Work`], for the strips and chunks that add to
/// disjoint slots.
#[derive(Clone, Copy)]
pub(crate) struct ForcePtrs {
    pub fx: SyncPtr<f64>,
    pub fy: SyncPtr<f64>,
    pub tq: SyncPtr<f64>,
}

impl Work {
    /// Pointers to every array (valid until the arrays are resized).
    pub(crate) fn ptrs(&mut self) -> WorkPtrs {
        WorkPtrs {
            vx: SyncPtr(self.vx.as_mut_ptr()),
            vy: SyncPtr(self.vy.as_mut_ptr()),
            spin: SyncPtr(self.spin.as_mut_ptr()),
            fx: SyncPtr(self.fx.as_mut_ptr()),
            fy: SyncPtr(self.fy.as_mut_ptr()),
            tq: SyncPtr(self.tq.as_mut_ptr()),
        }
    }

    /// Pointers to the force arrays (valid until the arrays are resized).
    pub(crate) fn force_ptrs(&mut self) -> ForcePtrs {
        ForcePtrs {
            fx: SyncPtr(self.fx.as_mut_ptr()),
            fy: SyncPtr(self.fy.as_mut_ptr()),
            tq: SyncPtr(self.tq.as_mut_ptr()),
        }
    }
}
