//! Engine benchmark: ns per particle-step on the paper's 300 × 40, ρ = 3 fluid.
#![allow(clippy::needless_range_loop)]
//!
//! `cargo bench -p mechanopore-core --bench engine -- [--threads K] [--steps N] [--mode M] [--lx L --ly H] [--skin S] [--precision double|mixed]`
//! modes: `pairs` (the pair kernel alone, ns per pair), `philox`, `dpd` (standard DPD: γ⊥ = 0, spin off, periodic — the LAMMPS `pair dpd` system),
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

/// Prints `message` and exits with status 2 (a bad argument).
fn usage(message: &str) -> ! {
    eprintln!("{message}");
    std::process::exit(2)
}

/// The value of option `name` as a number, if given (exits with a message if it is not one).
fn number<T: std::str::FromStr>(args: &[String], name: &str) -> Option<T> {
    arg(args, name).map(|v| {
        v.parse()
            .unwrap_or_else(|_| usage(&format!("{name}: {v:?} is not a number of the right kind")))
    })
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let threads: usize = number(&args, "--threads").unwrap_or(1);
    let steps: u64 = number(&args, "--steps").unwrap_or(1000);
    let lx: f64 = number(&args, "--lx").unwrap_or(300.0);
    let ly: f64 = number(&args, "--ly").unwrap_or(40.0);
    let skin: Option<f64> = number(&args, "--skin");
    let precision = match arg(&args, "--precision").as_deref() {
        None | Some("double") => mechanopore_core::model::PairPrecision::Double,
        Some("mixed") => mechanopore_core::model::PairPrecision::Mixed,
        Some(other) => usage(&format!(
            "--precision: {other:?} is neither double nor mixed"
        )),
    };
    if arg(&args, "--mode").as_deref() == Some("philox") {
        philox_cost();
        return;
    }
    if arg(&args, "--mode").as_deref() == Some("pairs") {
        pair_cost();
        return;
    }
    if args.iter().any(|a| a == "--checksum") {
        checksums(threads, steps);
        return;
    }
    let modes: Vec<String> = match arg(&args, "--mode") {
        Some(m) if ["dpd", "fdpd", "fdpd-walls"].contains(&m.as_str()) => vec![m],
        Some(m) => usage(&format!(
            "--mode: unknown mode {m:?}; the modes are pairs, philox, dpd, fdpd, fdpd-walls \
                 (--checksum prints the fdpd-walls and capsule checksums)"
        )),
        None => vec!["dpd".into(), "fdpd".into(), "fdpd-walls".into()],
    };
    for mode in modes {
        let mut m = common::model(lx, ly, mode != "fdpd-walls");
        if let Some(skin) = skin {
            m.skin = skin;
        }
        m.pair_precision = precision;
        match mode.as_str() {
            "dpd" => {
                m.pairs[0].gamma_perp = 0.0;
                m.spin = false;
            }
            "fdpd" => {}
            "fdpd-walls" => m.body_force = [0.06, 0.0],
            other => unreachable!("mode {other} was checked above"),
        }
        let s = common::fluid(&m, 3.0, 1);
        let n = s.len();
        let mut e = common::engine(m, s, threads);
        e.run(200).expect("warm-up");
        let r0 = e.list_rebuilds();
        let (t0, c0) = (Instant::now(), cpu_seconds());
        e.run(steps).expect("run");
        let per_rebuild = steps as f64 / (e.list_rebuilds() - r0).max(1) as f64;
        let secs = t0.elapsed().as_secs_f64();
        let cpu = cpu_seconds() - c0;
        let ns = secs * 1e9 / (n as f64 * steps as f64);
        let cpu_ns = cpu * 1e9 / (n as f64 * steps as f64);
        let th = e.thermo();
        let rss = rss_bytes() / n as f64;
        let heap = e.heap_bytes().iter().map(|p| p.1).sum::<usize>() as f64 / n as f64;
        println!(
            "mechanopore mode={mode} precision={} threads={threads} N={n} steps={steps} seconds={secs:.3} ns_per_particle_step={ns:.1} cpu_ns_per_particle_step={cpu_ns:.1} rss_bytes_per_particle={rss:.0} buffer_bytes_per_particle={heap:.0} kin_x={:.4} kin_y={:.4} kin_rot={:.4} steps_per_list_rebuild={per_rebuild:.1}",
            precision.name(),
            th.kin_x,
            th.kin_y,
            th.kin_rot
        );
    }
}

/// CPU time (user + system, all threads) of this process, from /proc/self/stat (Linux; 0
/// elsewhere). On a shared machine it is a steadier figure than wall time; with several threads
/// it sums their time.
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // fields after the parenthesised command name; utime and stime are fields 14 and 15
    let rest = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11).and_then(|v| v.parse().ok()).unwrap_or(0.0)
        + f.get(12).and_then(|v| v.parse().ok()).unwrap_or(0.0);
    ticks / 100.0
}

/// Resident set size of this process in bytes (VmRSS, Linux; 0 elsewhere): includes the
/// binary and the thread stacks, so it overstates the per-particle figure at small N.
fn rss_bytes() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(0.0, |kb| kb * 1024.0)
}

/// Cost of the batched pair evaluation alone (Philox noise and kernel, `pairs::evaluate`) per
/// pair inside the cutoff, for DPD (one noise word used, no transverse terms) and full FDPD:
/// the floor under any pair loop that evaluates each pair once per step with this noise.
pub fn pair_cost() {
    use mechanopore_core::forces::PairParams;
    use mechanopore_core::model::PairPrecision;
    use mechanopore_core::pairs::{evaluate, PairBatch, PairEnv, PairOut, BATCH};
    use mechanopore_core::rng::Noise;
    let params = [PairParams::new(50.0, 45.0, 45.0, 1.0, 0.1, 0.005)];
    // 64 batches of pairs uniform in the unit disc (as in a fluid), full lanes
    let mut lcg = common::Lcg(1);
    let mut rnd = || lcg.uniform();
    let batches: Vec<PairBatch> = (0..64)
        .map(|_| {
            let mut b = PairBatch {
                n: BATCH,
                ..Default::default()
            };
            for l in 0..BATCH {
                let (mut dx, mut dy) = (1.0, 1.0);
                while dx * dx + dy * dy >= 1.0 {
                    dx = 2.0 * rnd() - 1.0;
                    dy = 2.0 * rnd() - 1.0;
                }
                b.dx[l] = dx;
                b.dy[l] = dy;
                b.r2[l] = dx * dx + dy * dy;
                b.dvx[l] = rnd() - 0.5;
                b.dvy[l] = rnd() - 0.5;
                b.wbar[l] = rnd() - 0.5;
                b.id_lo[l] = (rnd() * 18000.0) as u32;
                b.id_hi[l] = b.id_lo[l] + 1 + (rnd() * 18000.0) as u32;
            }
            b
        })
        .collect();
    let mut out = PairOut::default();
    let reps = 3000u64;
    let pairs = (reps * batches.len() as u64 * BATCH as u64) as f64;
    for (name, transverse) in [("dpd", false), ("fdpd", true)] {
        for (precision, simd) in [
            (PairPrecision::Double, true),
            (PairPrecision::Double, false),
            (PairPrecision::Mixed, true),
            (PairPrecision::Mixed, false),
        ] {
            let mut acc = 0.0;
            let t0 = Instant::now();
            for r in 0..reps {
                let env = PairEnv {
                    params: &params,
                    seed: 7,
                    step: r,
                    noise: Noise::Uniform,
                    precision,
                };
                for b in &batches {
                    if transverse {
                        evaluate::<true>(&env, b, &mut out, simd);
                    } else {
                        evaluate::<false>(&env, b, &mut out, simd);
                    }
                    acc += out.fx[r as usize % BATCH];
                }
            }
            let ns = t0.elapsed().as_secs_f64() * 1e9 / pairs;
            println!(
                "pairs kernel={name} precision={} simd={simd} ns_per_pair={ns:.2} ({acc:.3e})",
                precision.name()
            );
        }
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

/// Fingerprints of short runs in every mode, with and without a capsule.
fn checksums(threads: usize, steps: u64) {
    for mode in common::FINGERPRINT_MODES {
        println!(
            "checksum mode={mode} threads={threads} steps={steps} {:016x}",
            common::fingerprint_run(mode, threads, steps)
        );
    }
}
