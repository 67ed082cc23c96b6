//! Engine benchmark: ns per particle-step on the paper's 300 × 40, ρ = 3 fluid.
#![allow(clippy::needless_range_loop)]
//!
//! `cargo bench -p mechanopore-core --bench engine -- [--threads K] [--steps N] [--mode M] [--lx L --ly H]`
//! modes: `dpd` (standard DPD: γ⊥ = 0, spin off, periodic — the LAMMPS `pair dpd` system),
//! `fdpd` (full FDPD, periodic), `fdpd-walls` (full FDPD between walls y = 0, H, f = 0.06).
//! Prints one line of key=value pairs per mode.

#[path = "../tests/common.rs"]
mod common;

use std::time::Instant;

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let threads: usize = arg(&args, "--threads").map_or(1, |v| v.parse().expect("--threads"));
    let steps: u64 = arg(&args, "--steps").map_or(1000, |v| v.parse().expect("--steps"));
    let lx: f64 = arg(&args, "--lx").map_or(300.0, |v| v.parse().expect("--lx"));
    let ly: f64 = arg(&args, "--ly").map_or(40.0, |v| v.parse().expect("--ly"));
    if arg(&args, "--mode").as_deref() == Some("philox") {
        philox_cost();
        return;
    }
    let modes: Vec<String> = match arg(&args, "--mode") {
        Some(m) => vec![m],
        None => vec!["dpd".into(), "fdpd".into(), "fdpd-walls".into()],
    };
    for mode in modes {
        let mut m = common::model(lx, ly, mode != "fdpd-walls");
        match mode.as_str() {
            "dpd" => {
                m.pairs[0].gamma_perp = 0.0;
                m.spin = false;
            }
            "fdpd" => {}
            "fdpd-walls" => m.body_force = [0.06, 0.0],
            other => panic!("unknown mode {other}"),
        }
        let s = common::fluid(&m, 3.0, 1);
        let n = s.len();
        let mut e = common::engine(m, s, threads);
        e.run(200).expect("warm-up");
        let t0 = Instant::now();
        e.run(steps).expect("run");
        let secs = t0.elapsed().as_secs_f64();
        let ns = secs * 1e9 / (n as f64 * steps as f64);
        let th = e.thermo();
        println!(
            "mechanopore mode={mode} threads={threads} N={n} steps={steps} seconds={secs:.3} ns_per_particle_step={ns:.1} kin_x={:.4} kin_y={:.4} kin_rot={:.4}",
            th.kin_x, th.kin_y, th.kin_rot
        );
    }
}

#[allow(dead_code)]
pub fn philox_cost() {
    use mechanopore_core::rng;
    let n = 10_000_000u32;
    let t0 = Instant::now();
    let mut acc = 0u32;
    let mut k = 0;
    while k < n {
        let mut ctr = [[0u32; 64]; 4];
        for l in 0..64 {
            ctr[0][l] = k + l as u32;
            ctr[1][l] = 7;
            ctr[2][l] = 3;
        }
        rng::philox4x32_10_lanes(&mut ctr, [1, 2]);
        for l in 0..64 {
            acc ^= ctr[0][l] ^ ctr[1][l];
        }
        k += 64;
    }
    println!(
        "philox lanes: {:.2} ns per block ({acc})",
        t0.elapsed().as_secs_f64() * 1e9 / n as f64
    );
    let t0 = Instant::now();
    for k in 0..n {
        let w = rng::philox4x32_10([k, 7, 3, 0], [1, 2]);
        acc ^= w[0] ^ w[1];
    }
    println!(
        "philox scalar: {:.2} ns per block ({acc})",
        t0.elapsed().as_secs_f64() * 1e9 / n as f64
    );
}
