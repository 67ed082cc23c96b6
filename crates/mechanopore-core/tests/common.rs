//! Fixture factories for small systems.
#![allow(dead_code)]

use mechanopore_core::model::{FluidSide, Model, PairModel, PairPrecision, PolylineModel};
use mechanopore_core::{Engine, State};

/// A small deterministic generator for test set-ups (not the engine's noise).
pub struct Lcg(pub u64);
impl Lcg {
    pub fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// The paper's parameters on an lx × ly box; walls y = 0 and y = ly unless periodic.
pub fn model(lx: f64, ly: f64, periodic: bool) -> Model {
    let polylines = if periodic {
        vec![]
    } else {
        vec![
            PolylineModel {
                points: vec![[0.0, 0.0], [lx, 0.0]],
                fluid_side: FluidSide::Left,
                closed: false,
                velocity: [0.0, 0.0],
            },
            PolylineModel {
                points: vec![[lx, ly], [0.0, ly]],
                fluid_side: FluidSide::Left,
                closed: false,
                velocity: [0.0, 0.0],
            },
        ]
    };
    Model {
        seed: 42,
        ..Model::paper_fluid(lx, ly, periodic, polylines)
    }
}

/// Random fluid at density rho with thermal velocities and spins (zero total momentum).
pub fn fluid(m: &Model, rho: f64, seed: u64) -> State {
    let n = (rho * m.lx * m.ly).round() as usize;
    let mut g = Lcg(seed);
    let mut s = State::default();
    let sv = (m.kbt / m.mass).sqrt();
    let sw = (m.kbt / m.inertia).sqrt();
    for i in 0..n {
        s.x.push(g.uniform() * m.lx);
        s.y.push(if m.periodic_y {
            g.uniform() * m.ly
        } else {
            1e-6 + g.uniform() * (m.ly - 2e-6)
        });
        s.vx.push(sv * g.normal());
        s.vy.push(sv * g.normal());
        s.spin.push(sw * g.normal());
        s.id.push(i as u32);
        s.kind.push(0);
    }
    let (mx, my) = (
        s.vx.iter().sum::<f64>() / n as f64,
        s.vy.iter().sum::<f64>() / n as f64,
    );
    s.vx.iter_mut().for_each(|v| *v -= mx);
    s.vy.iter_mut().for_each(|v| *v -= my);
    s.fx = vec![0.0; n];
    s.fy = vec![0.0; n];
    s.torque = vec![0.0; n];
    s
}

pub fn engine(m: Model, s: State, threads: usize) -> Engine {
    Engine::new(m, s, 0, threads, true).expect("engine")
}

/// Adds a capsule of `nc` beads of radius `r0` centred at (cx, cy) with the paper's constants:
/// kinds fluid + capsule, fluid–capsule rc = 1, capsule–capsule rc = 1.5 (physics.md §2.7, §5).
pub fn with_capsule(m: &mut Model, s: &mut State, cx: f64, cy: f64, r0: f64, nc: usize) {
    use mechanopore_core::membranes::CapsuleModel;
    if m.kinds.len() == 1 {
        m.kinds.push("capsule".into());
        let base = m.pairs[0].clone();
        m.pairs.push(PairModel {
            kind_b: "capsule".into(),
            ..base.clone()
        });
        m.pairs.push(PairModel {
            kind_a: "capsule".into(),
            kind_b: "capsule".into(),
            r_cut: 1.5,
            ..base
        });
    }
    let first = s.id.iter().copied().max().map_or(0, |v| v + 1);
    let mut ids = Vec::new();
    for k in 0..=nc {
        let (x, y) = if k == nc {
            (cx, cy)
        } else {
            let t = std::f64::consts::TAU * k as f64 / nc as f64;
            (cx + r0 * t.cos(), cy + r0 * t.sin())
        };
        s.x.push(x.rem_euclid(m.lx));
        s.y.push(y);
        s.vx.push(0.0);
        s.vy.push(0.0);
        s.spin.push(0.0);
        s.fx.push(0.0);
        s.fy.push(0.0);
        s.torque.push(0.0);
        s.id.push(first + k as u32);
        s.kind.push(1);
        ids.push(first + k as u32);
    }
    let centre_id = ids.pop().unwrap();
    m.capsules.push(CapsuleModel {
        centre_id,
        bead_ids: ids,
        spring_rest: 2.0 * r0 * (std::f64::consts::PI / nc as f64).sin(),
        radial_rest: r0,
        spring_constant: 800.0,
        radial_constant: 1600.0,
        area_constant: 6000.0,
        area_terms: 1.0,
        area_ref: std::f64::consts::PI * r0 * r0,
        bonded_conservative: false,
        bending_constant: 0.0,
        membrane: Default::default(),
    });
}

/// The engine's forces and torques at its current state (list, long pairs, membranes, walls)
/// equal the brute-force oracle's to 10⁻¹² of the largest magnitude; `what` names the case.
pub fn assert_forces_are_the_oracles(e: &mut Engine, what: &str) {
    let (fx, fy, tq) = e.evaluate_forces();
    let (bx, by, bt) = e.evaluate_forces_bruteforce();
    for (name, a, b) in [("fx", &fx, &bx), ("fy", &fy, &by), ("torque", &tq, &bt)] {
        let d = max_rel_diff(a, b);
        assert!(d < 1e-12, "{name} {what}: relative difference {d:.2e}");
    }
}

/// Largest absolute difference relative to the largest magnitude of `b` (at least 1).
pub fn max_rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
        / scale
}

/// FNV-1a over the bits of a snapshot and the thermo sums: an exact fingerprint of a run, for
/// checking that an optimisation leaves the trajectory bitwise unchanged.
pub fn fingerprint(e: &Engine) -> u64 {
    let s = e.snapshot();
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut eat = |v: u64| {
        for b in v.to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    for a in [&s.x, &s.y, &s.vx, &s.vy, &s.spin, &s.fx, &s.fy, &s.torque] {
        a.iter().for_each(|v| eat(v.to_bits()));
    }
    s.id.iter().for_each(|&v| eat(v as u64));
    eat(e.thermo().virial_sum.to_bits());
    h
}

/// The modes of `fingerprint_run`.
pub const FINGERPRINT_MODES: [&str; 4] = ["dpd", "fdpd", "fdpd-walls", "capsule"];

/// The fingerprint after `steps` steps of a 40 × 20 fluid at ρ = 3 in one of
/// `FINGERPRINT_MODES`: standard DPD and full FDPD (periodic), FDPD between walls under a body
/// force, and the same with a 40-bead capsule.
pub fn fingerprint_run(mode: &str, threads: usize, steps: u64) -> u64 {
    fingerprint_run_in(PairPrecision::Double, mode, threads, steps)
}

/// `fingerprint_run` with the pair kernel in `precision`.
pub fn fingerprint_run_in(precision: PairPrecision, mode: &str, threads: usize, steps: u64) -> u64 {
    let mut e = fingerprint_engine_in(precision, mode, threads);
    e.run(steps).expect("run");
    fingerprint(&e)
}

/// The engine of `fingerprint_run` at step 0.
pub fn fingerprint_engine(mode: &str, threads: usize) -> Engine {
    fingerprint_engine_in(PairPrecision::Double, mode, threads)
}

/// The engine of `fingerprint_run_in` at step 0.
pub fn fingerprint_engine_in(precision: PairPrecision, mode: &str, threads: usize) -> Engine {
    let mut m = model(40.0, 20.0, mode == "dpd" || mode == "fdpd");
    m.pair_precision = precision;
    match mode {
        "dpd" => {
            m.pairs[0].gamma_perp = 0.0;
            m.spin = false;
        }
        "fdpd-walls" | "capsule" => m.body_force = [0.06, 0.0],
        "fdpd" => {}
        other => panic!("unknown fingerprint mode {other}"),
    }
    let mut s = fluid(&m, 3.0, 5);
    if mode == "capsule" {
        with_capsule(&mut m, &mut s, 20.0, 10.0, 6.0, 40);
    }
    engine(m, s, threads)
}
