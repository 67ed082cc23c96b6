//! Pure interaction kernels: a kernel sees one pair's geometry, velocities and noise and returns
//! the force on the first particle and the torque (the same on both). `fdpd.rs` is the FDPD pair
//! force between particles, `wall.rs` the force of a wall's imaginary particle. The loops that
//! find the pairs are elsewhere: the Verlet list and the long pairs in `neighbors/`, the batched
//! (SIMD) evaluation of the list's pairs in `pairs.rs`, the brute-force reference in
//! `oracle.rs`.

pub mod fdpd;
#[allow(unsafe_code)]
pub mod wall;

pub use fdpd::{fdpd_pair, PairParams};
pub use wall::{wall_force, WallContact, WallParams};

/// Result of a pair kernel: force on i (−force on j), torque on both, r_ij·F^C for the virial.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PairForce {
    pub fx: f64,
    pub fy: f64,
    pub torque: f64,
    pub virial: f64,
}
