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
//! Lint policy: `needless_range_loop` is allowed crate-wide (see below).
//! Further: `unsafe` is confined to `engine.rs` and `pairs.rs`: disjoint index ranges written from
//! parallel tasks (each use states why it is disjoint); clippy's `too_many_arguments` is allowed on
//! the force kernels, which take a pair's scalars by value so they inline into the loops.

// Index loops over several structure-of-arrays vectors at once read clearer than zipped
// iterators and compile to the same vector code.
#![allow(clippy::needless_range_loop)]

pub mod engine;
pub mod error;
pub mod forces;
pub mod membranes;
pub mod model;
pub mod observe;
pub mod pairs;
pub mod rng;
pub mod state;
pub mod walls;

pub use engine::Engine;
pub use error::{Error, Result};
pub use model::Model;
pub use state::State;
