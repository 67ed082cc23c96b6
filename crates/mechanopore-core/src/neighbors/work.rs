//! The working arrays of a force evaluation, in the state's own order (which is the cell order
//! of the last list rebuild): the predicted velocities and spins that the force loops read, the
//! forces and torques they add to, and the raw pointers through which parallel tasks write their
//! disjoint slots. Positions, identifiers and kinds are read from the state itself.
//!
//! A particle's new force and torque are one 32-byte slot, (fx, fy, torque, 0) ([`Slot`]),
//! instead of three arrays: the pair scatter then adds a pair's force to slot i and its reaction
//! to slot j with one vector load, add and store each, where three arrays took three of each
//! (the stores bounded the scatter; bench/RESULTS.md, 2026-12-24). Each lane is its own IEEE
//! addition in the same order as before, so the layout changes no bit.

use crate::parallel::SyncPtr;

/// Doubles per vector register in the candidate scan (the padding of the list's neighbours).
pub(crate) const LANES: usize = 4;

/// One particle's new force and torque, [fx, fy, torque, 0], aligned to 32 bytes so that a
/// slot is one aligned 256-bit load or store. Lane 3 only ever receives + 0.0.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
#[repr(C, align(32))]
pub(crate) struct Slot(pub(crate) [f64; 4]);

impl Slot {
    /// Adds the force `v[0..2]` and the torque `v[2]`.
    #[inline(always)]
    pub(crate) fn add(&mut self, v: [f64; 3]) {
        let a = self.0;
        self.0 = [a[0] + v[0], a[1] + v[1], a[2] + v[2], a[3] + 0.0];
    }

    /// The other particle's share of a pair's `v` = (fx, fy, torque): minus the force, the same
    /// torque.
    #[inline(always)]
    pub(crate) fn add_reaction(&mut self, v: [f64; 3]) {
        let a = self.0;
        self.0 = [a[0] - v[0], a[1] - v[1], a[2] + v[2], a[3] + 0.0];
    }

    /// Adds the force (fx, fy) and leaves the torque.
    #[inline(always)]
    pub(crate) fn add_xy(&mut self, fx: f64, fy: f64) {
        self.0[0] += fx;
        self.0[1] += fy;
    }
}

/// Predicted velocities ṽ, ω̃ and the new forces, one entry per particle of the state.
///
/// The predicted velocity and spin of particle k are one record, `v[3k..3k + 3]` = (ṽx, ṽy,
/// ω̃), so that the batch preparation of the pair loop takes a particle's three in one 256-bit
/// load (which reads one double past the record: `v` ends with a padding double so that the
/// last record's load stays inside it). Three arrays cost the same 24 bytes a particle but
/// three loads (and three inserts) a particle.
#[derive(Debug, Default, Clone)]
pub(crate) struct Work {
    /// The records (ṽx, ṽy, ω̃) of the particles, then one padding double.
    pub(crate) v: Vec<f64>,
    /// The new force and torque of each particle.
    pub(crate) f: Vec<Slot>,
}

/// Doubles per record of `Work::v`.
pub(crate) const REC: usize = 3;

impl Work {
    /// Bytes of the arrays' buffers (their capacities).
    pub(crate) fn heap_bytes(&self) -> usize {
        8 * self.v.capacity() + std::mem::size_of::<Slot>() * self.f.capacity()
    }

    /// The number of particles.
    pub(crate) fn len(&self) -> usize {
        self.f.len()
    }

    /// ṽx of particle k.
    #[inline(always)]
    pub(crate) fn vx(&self, k: usize) -> f64 {
        self.v[REC * k]
    }

    /// ṽy of particle k.
    #[inline(always)]
    pub(crate) fn vy(&self, k: usize) -> f64 {
        self.v[REC * k + 1]
    }

    /// ω̃ of particle k.
    #[inline(always)]
    pub(crate) fn spin(&self, k: usize) -> f64 {
        self.v[REC * k + 2]
    }

    /// Sizes every array for `n` particles.
    pub(crate) fn resize(&mut self, n: usize) {
        self.v.resize(REC * n + 1, 0.0);
        self.f.resize(n, Slot::default());
    }

    /// Buffers for a re-sort of `n` particles, which it may overwrite: `n` doubles (in the
    /// velocity records) and `n` words for the sort order (in the force slots), all of them
    /// dead between steps (the next predictor rewrites every array).
    pub(crate) fn sort_buffers(&mut self, n: usize) -> (&mut [f64], &mut [u32]) {
        self.resize(n);
        let f = &mut self.f;
        // SAFETY: a slot is 32 bytes of plain f64s (repr(C), no padding), which any bit
        // pattern is, and u32's alignment divides the slot's; the view borrows `f` mutably and
        // covers its n slots only (8 n words).
        let words =
            unsafe { std::slice::from_raw_parts_mut(f.as_mut_ptr() as *mut u32, 8 * f.len()) };
        (&mut self.v[..n], &mut words[..n])
    }

    /// The forces as three arrays (fx, fy, torque).
    pub(crate) fn forces(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let lane = |q: usize| self.f.iter().map(|s| s.0[q]).collect::<Vec<f64>>();
        (lane(0), lane(1), lane(2))
    }
}

/// Raw pointers to every array of a [`Work`], for the predictor (chunks write disjoint slots).
#[derive(Clone, Copy)]
pub(crate) struct WorkPtrs {
    /// The velocity records (`REC` doubles a particle).
    pub v: SyncPtr<f64>,
    pub f: SyncPtr<Slot>,
}

/// A raw pointer to the force slots of a [`Work`], for the strips and chunks that add to
/// disjoint slots.
#[derive(Clone, Copy)]
pub(crate) struct ForcePtrs {
    pub f: SyncPtr<Slot>,
}

impl Work {
    /// Pointers to every array (valid until the arrays are resized).
    pub(crate) fn ptrs(&mut self) -> WorkPtrs {
        WorkPtrs {
            v: SyncPtr(self.v.as_mut_ptr()),
            f: SyncPtr(self.f.as_mut_ptr()),
        }
    }

    /// A pointer to the force slots (valid until the arrays are resized).
    pub(crate) fn force_ptrs(&mut self) -> ForcePtrs {
        ForcePtrs {
            f: SyncPtr(self.f.as_mut_ptr()),
        }
    }
}
