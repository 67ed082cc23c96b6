//! # mechanopore-core
//!
//! A two-dimensional finite-size dissipative particle dynamics (FDPD) engine: particles with
//! position, velocity and spin; conservative, central and transverse dissipative, rotational and
//! random pair forces (Pan, Pivkin & Karniadakis 2008); the modified velocity-Verlet scheme;
//! x-periodic boxes bounded in y by walls made of polylines that act through an imaginary particle
//! at the nearest wall point (Ranjith, Patnaik & Vedantam 2013); a body force. It reproduces the
//! model of Rajkamal & Vedantam (2021); every equation and choice is in `docs/physics.md` of the
//! shared specification, and each module's docs carry the equations they implement.
//!
//! Units: DPD units, length = rc (fluid cutoff, 0.5 µm in the paper's mapping), mass = particle
//! mass, energy such that kBT = 0.1. 2D conventions: a × b = a_x b_y − a_y b_x is a scalar;
//! r × (ω ẑ) = ω (r_y, −r_x); e⊥ = (−e_y, e_x).
//!
//! Layout, by physical role: `engine.rs` orchestrates a step; `integrate/` (drift, predictor,
//! kick), `neighbors/` (cell binning, the Verlet list and its pair loop, long pairs), `forces/`
//! (FDPD and wall kernels), `pairs/` (the batched, SIMD evaluation of the list's pairs), `walls/`
//! (geometry, the crossing rule), `membranes/` (one file per elastic term, the bead table, the
//! bounce-back), `domain.rs` (minimum image, wrapping), `parallel.rs` (pool, chunks, strips),
//! `rng.rs` (every random stream), `oracle.rs` (the brute-force reference of the tests).
//!
//! Lint policy: `needless_range_loop` and `manual_is_multiple_of` are allowed crate-wide (see
//! below). `unsafe` is denied crate-wide and allowed only on the modules that write disjoint
//! index ranges from parallel tasks through `parallel::SyncPtr` or run a SIMD path:
//! `parallel.rs`, `neighbors/cells.rs` (binning), `neighbors/verlet.rs` (the strips' scatter,
//! the unchecked batch gather and the AVX2 candidate scans), `integrate/predict.rs`,
//! `integrate/drift.rs`, `integrate/kick.rs` and `forces/wall.rs` (the per-chunk writes) and
//! `pairs/` (the AVX2 and AVX-512 kernels). Each use states why its indices are disjoint or why
//! the CPU has the feature. clippy's `too_many_arguments` is allowed on the force kernels, which
//! take a pair's scalars by value so they inline into the loops.

// Index loops over several structure-of-arrays vectors at once read clearer than zipped
// iterators and compile to the same vector code.
#![allow(clippy::needless_range_loop)]
// The AVX-512 pair path raised the MSRV to 1.89, which turns on `manual_is_multiple_of` (stable
// since 1.87); engine.rs uses `is_multiple_of`, the const assertion of `pairs/avx512.rs` does not
// yet, so the lint stays allowed.
#![allow(clippy::manual_is_multiple_of)]
// `unsafe` only where the lint policy above allows it (`#[allow(unsafe_code)]` on those modules).
#![deny(unsafe_code)]

pub mod domain;
pub mod engine;
pub mod error;
pub mod forces;
mod ids;
mod integrate;
pub mod membranes;
pub mod model;
mod neighbors;
pub mod observe;
mod oracle;
#[allow(unsafe_code)]
pub mod pairs;
#[allow(unsafe_code)]
mod parallel;
pub mod portable;
pub mod rng;
pub mod state;
#[cfg(test)]
mod testing;
pub mod walls;

/// The version of the engine's trajectories. Runs are deterministic: the same model, state and
/// seed give bitwise the same trajectory on any thread count, after any restart, and on any
/// x86-64 CPU (any SIMD path). This number names that function. It changes whenever a change to
/// the engine changes the bits of any trajectory (a new summation order, another noise, a
/// physics fix), so that finished runs, cached developed flows and checkpoints made by another
/// version are never taken for this one's. The test `tests/fingerprint.rs` pins the
/// fingerprints and fails when they change.
///
/// - 1: the engine since its first release.
/// - 2: the same engine bits for the paper's model (the fingerprints of 1); capsules are now
///   inserted with their interior filled at the fluid's density (`capsule.interior`), and the
///   impermeable membrane and bending exist. Bumped so that runs, checkpoints and caches made
///   with the old insertion are never reused as this protocol's.
/// - 3: the Verlet neighbour list with a skin (`neighbors/verlet.rs`): the pairs are summed in
///   the list's order and the arrays are sorted at each rebuild, which changes the bits of every
///   trajectory (not its statistics); checkpoints carry the reference positions `x_ref`, `y_ref`.
///   The Gaussian noise also changed in this version: its logarithm and sine/cosine are
///   `portable.rs`'s instead of the platform's libm, so its bits are the same on every machine.
/// - 4: the list's rebuild rule measures each displacement from the middle of all the
///   displacements' range (`neighbors/verlet.rs`), so a flow that carries the whole fluid no
///   longer forces a rebuild; the rebuilds fall at other steps, which changes the bits of every
///   trajectory (not its statistics: the list holds every interacting pair either way).
pub const TRAJECTORY_VERSION: u32 = 4;

pub use engine::Engine;
pub use error::{Error, Result};
pub use model::Model;
pub use state::State;
