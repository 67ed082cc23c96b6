//! The working copies of the particles in cell order, which the force loops read and add to,
//! and the raw pointers through which parallel tasks write their disjoint slots.

use crate::parallel::SyncPtr;

/// Doubles per vector register in the candidate scan (the padding of `Work::x` and `y`).
pub(crate) const LANES: usize = 4;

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
    /// The number of particles.
    pub(crate) fn len(&self) -> usize {
        self.id.len()
    }

    /// Sizes every array for `n` particles (x and y with their padding).
    pub(crate) fn resize(&mut self, n: usize) {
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

/// Raw pointers to every array of a [`Work`], for the gather (chunks write disjoint slots).
#[derive(Clone, Copy)]
pub(crate) struct WorkPtrs {
    pub x: SyncPtr<f64>,
    pub y: SyncPtr<f64>,
    pub vx: SyncPtr<f64>,
    pub vy: SyncPtr<f64>,
    pub spin: SyncPtr<f64>,
    pub id: SyncPtr<u32>,
    pub kind: SyncPtr<u8>,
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
            x: SyncPtr(self.x.as_mut_ptr()),
            y: SyncPtr(self.y.as_mut_ptr()),
            vx: SyncPtr(self.vx.as_mut_ptr()),
            vy: SyncPtr(self.vy.as_mut_ptr()),
            spin: SyncPtr(self.spin.as_mut_ptr()),
            id: SyncPtr(self.id.as_mut_ptr()),
            kind: SyncPtr(self.kind.as_mut_ptr()),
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
