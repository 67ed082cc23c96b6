//! Physics invariants of the engine (physics.md §9: T-02, T-03, cell list = brute force,
//! determinism on 1 and 2 threads, restart).

mod common;
use common::*;
use mechanopore_core::model::{Model, PairPrecision};
use mechanopore_core::{Engine, Error};

/// Cell list = brute force, in a periodic box and in a walled channel, after some steps (so the
/// arrays are permuted and velocities are thermal).
#[test]
fn cell_list_equals_brute_force() {
    for periodic in [true, false] {
        let m = model(12.0, 9.0, periodic);
        let s = fluid(&m, 3.0, 3);
        let mut e = engine(m, s, 2);
        e.run(120).unwrap();
        assert_forces_are_the_oracles(&mut e, &format!("periodic={periodic}"));
    }
}

/// T-02: total momentum is conserved to round-off in a periodic box without body force.
#[test]
fn momentum_conservation() {
    let m = model(20.0, 20.0, true);
    let s = fluid(&m, 3.0, 5);
    let mut e = engine(m, s, 1);
    let t0 = e.thermo();
    let scale = (t0.n as f64 * 0.1f64).sqrt();
    for _ in 0..20 {
        e.run(500).unwrap();
        let t = e.thermo();
        assert!(
            (t.px - t0.px).abs() < 1e-10 * scale,
            "px drift {}",
            t.px - t0.px
        );
        assert!(
            (t.py - t0.py).abs() < 1e-10 * scale,
            "py drift {}",
            t.py - t0.py
        );
    }
}

/// T-03: orbital + spin angular momentum of an isolated cluster is conserved to round-off.
#[test]
fn angular_momentum_conservation() {
    // a 5 × 5 cluster at the centre of a 100 × 100 box: it expands (a = 50 is strongly
    // repulsive) but stays far from the periodic images over the 400 steps checked.
    let m = model(100.0, 100.0, true);
    let mut s = fluid(&model(20.0, 20.0, true), 3.0, 9);
    s.x.iter_mut().for_each(|x| *x += 40.0);
    s.y.iter_mut().for_each(|y| *y += 40.0);
    let keep: Vec<usize> = (0..s.len())
        .filter(|&i| (47.5..52.5).contains(&s.x[i]) && (47.5..52.5).contains(&s.y[i]))
        .collect();
    let pick = |v: &Vec<f64>| keep.iter().map(|&i| v[i]).collect::<Vec<f64>>();
    let mut c = s.clone();
    c.x = pick(&s.x);
    c.y = pick(&s.y);
    c.vx = pick(&s.vx);
    c.vy = pick(&s.vy);
    c.spin = pick(&s.spin);
    c.fx = pick(&s.fx);
    c.fy = pick(&s.fy);
    c.torque = pick(&s.torque);
    c.id = keep.iter().map(|&i| s.id[i]).collect();
    c.kind = keep.iter().map(|&i| s.kind[i]).collect();
    s = c;
    let mut e = engine(m, s, 1);
    let l0 = e.thermo().ang_mom;
    for _ in 0..8 {
        e.run(50).unwrap();
        let l = e.thermo().ang_mom;
        assert!(
            (l - l0).abs() < 1e-9 * (1.0 + l0.abs()),
            "L drift {}",
            l - l0
        );
    }
}

/// The channel of the determinism tests (walls, body force) with the pair kernel in
/// `precision`: each of them runs in both precisions.
fn channel(precision: PairPrecision) -> Model {
    let mut m = model(30.0, 10.0, false);
    m.body_force = [0.1, 0.0];
    m.pair_precision = precision;
    m
}

/// Bitwise equality on 1, 2 and 3 threads, with walls and body force (3 threads also cut the
/// binning into unequal parts), in both pair precisions.
#[test]
fn bitwise_equal_on_one_and_two_threads() {
    for precision in PairPrecision::ALL {
        let m = channel(precision);
        let s = fluid(&m, 3.0, 11);
        let mut a = engine(m.clone(), s.clone(), 1);
        a.run(300).unwrap();
        for threads in [2, 3] {
            let mut b = engine(m.clone(), s.clone(), threads);
            b.run(300).unwrap();
            assert_eq!(
                a.snapshot(),
                b.snapshot(),
                "{threads} threads {precision:?}"
            );
            assert_eq!(a.thermo(), b.thermo(), "{threads} threads {precision:?}");
        }
    }
}

/// A run continued from a snapshot (state + forces + step) is bitwise the same, in both pair
/// precisions.
#[test]
fn bitwise_restart() {
    for precision in PairPrecision::ALL {
        let m = channel(precision);
        let s = fluid(&m, 3.0, 13);
        let mut a = engine(m.clone(), s, 1);
        a.run(137).unwrap();
        let snap = a.snapshot();
        let mut b = Engine::new(m, snap, a.step(), 2, false).unwrap();
        a.run(263).unwrap();
        b.run(263).unwrap();
        assert_eq!(a.snapshot(), b.snapshot(), "{precision:?}");
    }
}

/// Mixed precision runs its own kernel: the same start gives another trajectory (the
/// statistics of the two are compared in tests/validation/test_precision.py).
#[test]
fn mixed_precision_runs_its_own_kernel() {
    let run = |precision| {
        let m = channel(precision);
        let s = fluid(&m, 3.0, 19);
        let mut e = engine(m, s, 1);
        e.run(50).unwrap();
        e.snapshot()
    };
    let (d, x) = (run(PairPrecision::Double), run(PairPrecision::Mixed));
    assert_ne!(d.x, x.x);
    assert!(max_rel_diff(&x.x, &d.x) < 1e-3, "50 steps stay close");
}

/// The list between rebuilds: its forces equal the brute-force oracle's at every step of a
/// run (periodic box and walled channel), so no pair within the cutoff is ever missing.
#[test]
fn verlet_list_equals_brute_force_at_every_step() {
    for periodic in [true, false] {
        let mut m = model(12.0, 9.0, periodic);
        m.sort_every = 1000;
        if !periodic {
            m.body_force = [0.1, 0.0];
        }
        let s = fluid(&m, 3.0, 7);
        let mut e = engine(m, s, 2);
        for step in 0..80 {
            e.run(1).unwrap();
            assert_forces_are_the_oracles(&mut e, &format!("periodic={periodic} step {step}"));
        }
        assert!(e.list_rebuilds() > 2, "the run rebuilt the list");
    }
}

/// The rebuild rule measures displacements from the middle of their range (module docs of
/// `neighbors/verlet.rs`): a fluid carried at 40 rc/τ along x and sheared along y (a particle
/// crosses the skin in two steps) keeps a list whose forces equal the brute-force oracle's at
/// every step, and the list is rebuilt far less often than every step (a rule on the raw
/// displacements would rebuild it at every step).
#[test]
fn a_carried_fluid_keeps_its_list() {
    let mut m = model(12.0, 9.0, true);
    m.sort_every = 1000;
    let mut s = fluid(&m, 3.0, 11);
    for k in 0..s.len() {
        s.vx[k] += 40.0 + 2.0 * (s.y[k] - 4.5) / 9.0;
        s.vy[k] -= 10.0;
    }
    let mut e = engine(m, s, 2);
    e.run(1).unwrap();
    let r0 = e.list_rebuilds();
    for step in 0..60 {
        e.run(1).unwrap();
        assert_forces_are_the_oracles(&mut e, &format!("step {step}"));
    }
    let every = 60.0 / (e.list_rebuilds() - r0).max(1) as f64;
    println!("carried fluid: the list is rebuilt every {every:.1} steps");
    assert!(every >= 4.0, "rebuilt every {every} steps");
}

/// A restart between two rebuilds (the snapshot's positions differ from its reference
/// positions, so the new engine must rebuild the old list from them) is bitwise the same; a
/// snapshot without references still restarts (the list is rebuilt from the positions).
#[test]
fn bitwise_restart_between_rebuilds() {
    for (precision, n) in PairPrecision::ALL
        .into_iter()
        .flat_map(|p| [61, 93].map(|n| (p, n)))
    {
        let m = channel(precision);
        let s = fluid(&m, 3.0, 17);
        let mut a = engine(m.clone(), s.clone(), 1);
        a.run(n).unwrap();
        let snap = a.snapshot();
        assert_eq!(snap.x_ref.len(), snap.x.len());
        assert_ne!(snap.x, snap.x_ref, "step {n} must lie between two rebuilds");
        let mut b = Engine::new(m.clone(), snap.clone(), a.step(), 3, false).unwrap();
        assert_eq!(
            b.list_rebuilds(),
            1,
            "the restart rebuilt the saved list only"
        );
        assert_eq!(b.snapshot(), snap, "the restart keeps the arrays as saved");
        a.run(n).unwrap();
        b.run(n).unwrap();
        assert_eq!(a.snapshot(), b.snapshot(), "restart at {n} {precision:?}");
        assert_eq!(a.thermo(), b.thermo(), "restart at {n} {precision:?}");
        let mut bare = snap.clone();
        bare.x_ref.clear();
        bare.y_ref.clear();
        let mut c = Engine::new(m.clone(), bare, n, 1, false).unwrap();
        c.run(10).unwrap();
    }
}

/// The scalar paths (candidate scan and batch kernel) give the bits of the SIMD paths, in both
/// pair precisions.
#[test]
fn scalar_path_equals_simd_path() {
    for precision in PairPrecision::ALL {
        for mode in FINGERPRINT_MODES {
            let run = |simd: bool| {
                let mut e = fingerprint_engine_in(precision, mode, 2);
                e.set_simd(simd);
                e.run(150).unwrap();
                fingerprint(&e)
            };
            assert_eq!(run(true), run(false), "{mode} {precision:?}");
        }
    }
}

/// How often the list is rebuilt in the paper fluid (dt = 0.005, kBT = 0.1, ρ = 3, skin 0.3):
/// printed (`--nocapture`), and checked to be far rarer than every step.
#[test]
fn rebuild_interval_of_the_paper_fluid() {
    let mut m = model(40.0, 20.0, false);
    m.body_force = [0.06, 0.0];
    m.sort_every = 1_000_000;
    let s = fluid(&m, 3.0, 5);
    let mut e = engine(m, s, 2);
    e.run(500).unwrap();
    let r0 = e.list_rebuilds();
    e.run(2000).unwrap();
    let every = 2000.0 / (e.list_rebuilds() - r0) as f64;
    println!("paper fluid: the list is rebuilt every {every:.1} steps");
    assert!(every > 5.0, "rebuilt every {every} steps");
}

/// A particle placed inside a wall is refused with its id; NaN stops with the step and id.
#[test]
fn errors_name_the_particle() {
    let m = model(12.0, 9.0, false);
    let mut s = fluid(&m, 1.0, 1);
    s.y[3] = 9.5;
    match Engine::new(m.clone(), s, 0, 1, true) {
        Err(Error::InvalidState { message, .. }) => {
            assert!(message.contains("particle 3"), "{message}")
        }
        other => panic!("expected InvalidState, got {:?}", other.err()),
    }
    let mut s = fluid(&m, 1.0, 1);
    s.vx[5] = 1e6;
    let mut e = Engine::new(m, s, 0, 1, false).unwrap_or_else(|_| panic!());
    match e.run(3) {
        Err(Error::BlowUp { step, id, .. }) => assert_eq!((step, id), (1, 5)),
        other => panic!("expected BlowUp, got {other:?}"),
    }
}

/// Walls that slide (simple shear): the cell list equals the brute-force oracle, and the fluid
/// between walls moving at ∓U develops an antisymmetric linear Couette profile. The walls slip:
/// the bulk shear rate is 0.68 × 2U/H (measured, 150 τ after the start) — the wall's friction
/// per unit length, about ρ γ⊥ / 3 ≈ 45 × the slip velocity, must carry the viscous stress,
/// and this fluid is far more viscous at a shear rate of 0.03 than in the Poiseuille flows
/// where α = 1 gives no slip (T-14). The bounds below are wide around that measurement.
#[test]
fn sliding_walls_shear_the_fluid() {
    let (lx, ly, u) = (20.0, 20.0, 0.4);
    let mut m = model(lx, ly, false);
    m.polylines[0].velocity = [-u, 0.0]; // bottom, runs +x
    m.polylines[1].velocity = [u, 0.0]; // top, runs −x
    let s = fluid(&m, 3.0, 41);
    let mut e = engine(m, s, 2);
    e.set_dt(0.0005).unwrap();
    e.run(400).unwrap();
    e.set_dt(0.005).unwrap();
    assert_forces_are_the_oracles(&mut e, "sliding walls");
    // momentum diffuses across in H²/ν ≈ 60 τ (ν = η/ρ ≈ 7): 150 τ to reach the steady profile
    e.run(30000).unwrap();
    let nb = 10;
    let (mut sum, mut cnt) = (vec![0.0; nb], vec![0.0; nb]);
    for _ in 0..200 {
        e.run(40).unwrap();
        let st = e.state();
        for i in 0..st.len() {
            let b = ((st.y[i] / ly * nb as f64) as usize).min(nb - 1);
            sum[b] += st.vx[i];
            cnt[b] += 1.0;
        }
    }
    let prof: Vec<f64> = (0..nb).map(|b| sum[b] / cnt[b]).collect();
    // least-squares slope over the bulk bins (one bin from each wall left out)
    let pts: Vec<(f64, f64)> = (1..nb - 1)
        .map(|b| ((b as f64 + 0.5) * ly / nb as f64, prof[b]))
        .collect();
    let n = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let slope = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
        / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    let want = 2.0 * u / ly;
    eprintln!("Couette slope {slope:.5} vs 2U/H {want:.5}, centre {my:.4}, profile {prof:.3?}");
    assert!(
        (0.5..=1.0).contains(&(slope / want)),
        "slope {slope} vs {want}"
    );
    assert!(my.abs() < 0.1 * u, "centre velocity {my}");
    assert!(
        prof.windows(2).all(|w| w[1] > w[0]),
        "not monotonic: {prof:?}"
    );
    assert!(
        prof[0] > -u && prof[nb - 1] < u,
        "the fluid outruns its walls: {prof:?}"
    );
}

/// Galilean invariance of the wall frame: two walls sliding at the same velocity carry the
/// fluid, at rest at the start, along with them (mean velocity within 3 % of the walls').
#[test]
fn walls_sliding_together_carry_the_fluid() {
    let (lx, ly, u) = (20.0, 10.0, 0.3);
    let mut m = model(lx, ly, false);
    m.polylines[0].velocity = [u, 0.0];
    m.polylines[1].velocity = [u, 0.0];
    let s = fluid(&m, 3.0, 43);
    let mut e = engine(m, s, 1);
    e.set_dt(0.0005).unwrap();
    e.run(400).unwrap();
    e.set_dt(0.005).unwrap();
    e.run(20000).unwrap();
    let mut mean = 0.0;
    for _ in 0..50 {
        e.run(40).unwrap();
        let t = e.thermo();
        mean += t.px / t.n as f64 / 50.0;
    }
    eprintln!("mean fluid velocity {mean:.4} with walls at {u}");
    assert!((mean / u - 1.0).abs() < 0.03, "mean {mean} vs {u}");
}

/// A wall can only slide along itself.
#[test]
fn a_wall_moving_across_itself_is_refused() {
    let mut m = model(20.0, 10.0, false);
    m.polylines[0].velocity = [0.0, 0.1];
    match mechanopore_core::Engine::new(m.clone(), fluid(&m, 1.0, 1), 0, 1, true) {
        Err(mechanopore_core::Error::InvalidModel { field, .. }) => {
            assert_eq!(field, "polylines[0].velocity")
        }
        Err(other) => panic!("unexpected error {other}"),
        Ok(_) => panic!("accepted a wall moving across itself"),
    }
}

/// `pair_precision` in the JSON model: absent means double, "mixed" and "double" parse, any
/// other value is refused with an error that names the field.
#[test]
fn pair_precision_is_validated() {
    let mut v = serde_json::to_value(model(12.0, 9.0, true)).unwrap();
    let parse = |v: &serde_json::Value| Model::from_json(&v.to_string());
    v.as_object_mut().unwrap().remove("pair_precision");
    assert_eq!(parse(&v).unwrap().pair_precision, PairPrecision::Double);
    for p in PairPrecision::ALL {
        v["pair_precision"] = p.name().into();
        assert_eq!(parse(&v).unwrap().pair_precision, p);
    }
    v["pair_precision"] = "single".into();
    let e = parse(&v).unwrap_err().to_string();
    assert!(
        e.contains("pair_precision") && e.contains("\"single\""),
        "{e}"
    );
}

/// The engine's buffers stay within the memory budget of issue 11 (≤ 200 B per particle, RSS
/// at 10⁶ particles in bench/RESULTS.md, whose allocator and binary add a few bytes): at most
/// 194 B per particle of buffers in a small walled channel of the paper fluid (190.7 measured
/// since the velocity records carry the identifier and kind, 182.7 before; the cells weigh
/// more in a small box), with the pair lists
/// at most a quarter larger than their entries, and no buffer growing over many rebuilds.
#[test]
fn buffers_stay_within_the_memory_budget() {
    let mut m = model(60.0, 20.0, false);
    m.body_force = [0.06, 0.0];
    let s = fluid(&m, 3.0, 5);
    let n = s.len();
    let mut e = engine(m, s, 1);
    e.run(100).unwrap();
    let total = |e: &Engine| e.heap_bytes().iter().map(|p| p.1).sum::<usize>();
    let lists = |e: &Engine| {
        e.heap_bytes()
            .iter()
            .find(|p| p.0 == "pair lists")
            .unwrap()
            .1
    };
    let (before, r0) = (total(&e), e.list_rebuilds());
    e.run(600).unwrap();
    assert!(e.list_rebuilds() >= r0 + 10, "too few rebuilds to test");
    let per = total(&e) as f64 / n as f64;
    assert!(
        per <= 194.0,
        "{per:.1} B per particle: {:?}",
        e.heap_bytes()
    );
    let entries = 4 * e.list_entries();
    assert!(
        lists(&e) as f64 <= 1.25 * entries as f64 + 4.0 * (n as f64 + 1024.0),
        "pair lists {} B for {} B of entries",
        lists(&e),
        entries
    );
    assert!(
        total(&e) as f64 <= 1.05 * before as f64,
        "buffers grew from {before} to {} B",
        total(&e)
    );
}
