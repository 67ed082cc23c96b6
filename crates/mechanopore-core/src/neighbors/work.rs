//! The working arrays of a force evaluation, in the state's own order (which is the cell order
//! of the last list rebuild): the predicted velocities and spins that the force loops read (with
//! a copy of each particle's identifier and kind, [`tag`], for the pair loop's batch
//! preparation), the forces and torques they add to, and the raw pointers through which parallel
//! tasks write their disjoint slots. Positions are read from the state itself, and so are the
//! identifiers and kinds everywhere but in that preparation.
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

/// One particle's predicted velocity record, (ṽx, ṽy, ω̃, tag), aligned to 32 bytes so that a
/// record is one aligned 256-bit load. The tag ([`tag`]) carries the particle's identifier and
/// kind, so that the batch preparation of the pair loop takes both from the record it loads
/// anyway instead of from two more arrays.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
#[repr(C, align(32))]
pub(crate) struct Rec(pub(crate) [f64; 4]);

/// The exponent bits of every [`tag`]: its value lies in [2, 4), a normal number, so that the
/// preparation's vector subtraction and addition, which take the tag lanes along (and discard
/// them), never meet a subnormal operand.
const TAG_EXPONENT: u64 = 0x4000_0000_0000_0000;

/// The tag lane of a record: the identifier in the low 32 bits of the mantissa, the kind in the
/// 8 above them.
#[inline(always)]
pub(crate) fn tag(id: u32, kind: u8) -> f64 {
    f64::from_bits(TAG_EXPONENT | (kind as u64) << 32 | id as u64)
}

/// Predicted velocities ṽ, ω̃ and the new forces, one entry per particle of the state.
///
/// The predicted velocity and spin of particle k are one record, `v[k]` = (ṽx, ṽy, ω̃, tag), so
/// that the batch preparation of the pair loop takes a particle's three, its identifier and its
/// kind in one aligned 256-bit load. Three arrays cost three loads (and three inserts) a
/// particle, and the identifier and kind two more.
#[derive(Debug, Default, Clone)]
pub(crate) struct Work {
    /// The records (ṽx, ṽy, ω̃, tag) of the particles.
    pub(crate) v: Vec<Rec>,
    /// The new force and torque of each particle.
    pub(crate) f: Vec<Slot>,
}

impl Work {
    /// Bytes of the arrays' buffers (their capacities).
    pub(crate) fn heap_bytes(&self) -> usize {
        std::mem::size_of::<Rec>() * self.v.capacity()
            + std::mem::size_of::<Slot>() * self.f.capacity()
    }

    /// The number of particles.
    pub(crate) fn len(&self) -> usize {
        self.f.len()
    }

    /// ṽx of particle k.
    #[inline(always)]
    pub(crate) fn vx(&self, k: usize) -> f64 {
        self.v[k].0[0]
    }

    /// ṽy of particle k.
    #[inline(always)]
    pub(crate) fn vy(&self, k: usize) -> f64 {
        self.v[k].0[1]
    }

    /// ω̃ of particle k.
    #[inline(always)]
    pub(crate) fn spin(&self, k: usize) -> f64 {
        self.v[k].0[2]
    }

    /// Sizes every array for `n` particles.
    pub(crate) fn resize(&mut self, n: usize) {
        self.v.resize(n, Rec::default());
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
        // SAFETY: a record is 32 bytes of plain f64s (repr(C), no padding); the view borrows
        // `v` mutably and covers its n records only (4 n doubles).
        let v = &mut self.v;
        let doubles =
            unsafe { std::slice::from_raw_parts_mut(v.as_mut_ptr() as *mut f64, 4 * v.len()) };
        (&mut doubles[..n], &mut words[..n])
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
    /// The velocity records.
    pub v: SyncPtr<Rec>,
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
