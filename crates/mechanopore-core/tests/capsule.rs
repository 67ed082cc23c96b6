//! The capsule in the engine: long pairs + membranes = brute force, conservation, determinism.

mod common;
use common::*;

/// Cell list + long-pair search + membrane forces = the brute-force oracle, with the capsule
/// straddling the periodic seam, after the arrays have been permuted.
#[test]
fn capsule_forces_equal_brute_force() {
    for bonded in [false, true] {
        let mut m = model(30.0, 30.0, true);
        let mut s = fluid(&m, 1.0, 21);
        with_capsule(&mut m, &mut s, 2.0, 15.0, 6.0, 40);
        m.capsules[0].bonded_conservative = bonded;
        let mut e = engine(m, s, 2);
        e.run(120).unwrap();
        assert_forces_are_the_oracles(&mut e, &format!("bonded={bonded}"));
    }
}

/// T-02 with a capsule: the membrane forces are internal, momentum stays constant.
#[test]
fn momentum_with_capsule() {
    let mut m = model(30.0, 30.0, true);
    let mut s = fluid(&m, 3.0, 23);
    with_capsule(&mut m, &mut s, 15.0, 15.0, 8.0, 50);
    let mut e = engine(m, s, 1);
    let t0 = e.thermo();
    e.run(1000).unwrap();
    let t = e.thermo();
    assert!(
        (t.px - t0.px).abs() < 1e-9 && (t.py - t0.py).abs() < 1e-9,
        "{} {}",
        t.px - t0.px,
        t.py - t0.py
    );
}

/// Bitwise equal on 1 and 2 threads with a capsule between walls under flow.
#[test]
fn capsule_bitwise_threads() {
    let mut m = model(40.0, 20.0, false);
    m.body_force = [0.06, 0.0];
    let mut s = fluid(&m, 3.0, 29);
    with_capsule(&mut m, &mut s, 20.0, 10.0, 6.0, 40);
    let mut a = engine(m.clone(), s.clone(), 1);
    let mut b = engine(m, s, 2);
    a.run(300).unwrap();
    b.run(300).unwrap();
    assert_eq!(a.snapshot(), b.snapshot());
}

/// Unknown capsule identifiers are refused with the field named.
#[test]
fn capsule_ids_checked() {
    let mut m = model(30.0, 30.0, true);
    let mut s = fluid(&m, 1.0, 1);
    with_capsule(&mut m, &mut s, 15.0, 15.0, 6.0, 20);
    m.capsules[0].bead_ids[3] = 999_999;
    match mechanopore_core::Engine::new(m, s, 0, 1, true) {
        Err(mechanopore_core::Error::InvalidModel { field, .. }) => {
            assert_eq!(field, "capsules[0].bead_ids")
        }
        Err(other) => panic!("unexpected error {other}"),
        Ok(_) => panic!("accepted an unknown id"),
    }
}

/// The set of particles inside capsule 0, fluid only (the centre bead excluded).
fn fluid_inside(e: &mechanopore_core::Engine) -> Vec<u32> {
    let centre = e.model().capsules[0].centre_id;
    let mut ids = e.inside_capsule(0).unwrap();
    ids.retain(|&id| id != centre);
    ids
}

/// A periodic 30 × 30 fluid at ρ = 3 with a 50-bead ring of radius 8 (bead gap 1.0 rc):
/// permeable, fluid leaks through; impermeable (with or without bending), nobody crosses, and
/// momentum stays constant to round-off.
#[test]
fn impermeable_membrane_keeps_its_fluid_and_momentum() {
    use mechanopore_core::membranes::Membrane;
    let mut exchanged = Vec::new();
    for (membrane, kb) in [
        (Membrane::Permeable, 0.0),
        (Membrane::Impermeable, 0.0),
        (Membrane::Impermeable, 20.0),
    ] {
        let mut m = model(30.0, 30.0, true);
        let mut s = fluid(&m, 3.0, 23);
        with_capsule(&mut m, &mut s, 15.0, 15.0, 8.0, 50);
        m.capsules[0].membrane = membrane;
        m.capsules[0].bending_constant = kb;
        let mut e = engine(m, s, 1);
        // let the random start relax before taking the labels
        e.set_dt(0.0005).unwrap();
        e.run(400).unwrap();
        e.set_dt(0.005).unwrap();
        let start = fluid_inside(&e);
        let t0 = e.thermo();
        e.run(1500).unwrap();
        let t = e.thermo();
        let end = fluid_inside(&e);
        let moved = start
            .iter()
            .filter(|id| end.binary_search(id).is_err())
            .count()
            + end
                .iter()
                .filter(|id| start.binary_search(id).is_err())
                .count();
        exchanged.push(moved);
        let (bounces, fallbacks, failures) = e.membrane_bounces();
        eprintln!("{membrane:?} kb={kb}: changed side {moved}, reflections {bounces}, fallbacks {fallbacks}, failures {failures}, inside {}", end.len());
        if membrane == Membrane::Impermeable {
            assert_eq!(moved, 0, "kb = {kb}: {moved} particles changed side");
            assert_eq!(failures, 0);
            assert!(bounces > 100, "only {bounces} reflections");
            assert!(
                (t.px - t0.px).abs() < 1e-9 && (t.py - t0.py).abs() < 1e-9,
                "momentum drift {} {}",
                t.px - t0.px,
                t.py - t0.py
            );
        } else {
            assert_eq!(bounces, 0);
        }
    }
    // the test can fail: the paper's ring leaks in the same run
    assert!(
        exchanged[0] > 5,
        "permeable ring exchanged only {}",
        exchanged[0]
    );
}

/// A 40 × 20 channel between walls under f = 0.06 (fluid seed `seed`) with a 40-bead capsule
/// of radius 6 in its middle, impermeable, with bending k_b = 10.
fn flowing_impermeable_capsule(
    seed: u64,
) -> (
    mechanopore_core::model::Model,
    mechanopore_core::state::State,
) {
    use mechanopore_core::membranes::Membrane;
    let mut m = model(40.0, 20.0, false);
    m.body_force = [0.06, 0.0];
    let mut s = fluid(&m, 3.0, seed);
    with_capsule(&mut m, &mut s, 20.0, 10.0, 6.0, 40);
    m.capsules[0].membrane = Membrane::Impermeable;
    m.capsules[0].bending_constant = 10.0;
    (m, s)
}

/// Impermeable membrane with bending under flow between walls: bitwise equal on 1, 2 and 3
/// threads, and after a restart from the saved state.
#[test]
fn impermeable_bitwise_threads_and_restart() {
    let (m, s) = flowing_impermeable_capsule(29);
    let mut a = engine(m.clone(), s.clone(), 1);
    let mut b = engine(m.clone(), s.clone(), 2);
    let mut c = engine(m.clone(), s, 3);
    a.run(300).unwrap();
    b.run(300).unwrap();
    c.run(150).unwrap();
    let mut c = mechanopore_core::Engine::new(m, c.snapshot(), c.step(), 3, false).unwrap();
    c.run(150).unwrap();
    assert!(a.membrane_bounces().0 > 0);
    assert_eq!(a.snapshot(), b.snapshot());
    assert_eq!(a.snapshot(), c.snapshot());
}

/// Bending and the impermeable membrane leave the cell list = brute force (bending is a
/// membrane force like the others).
#[test]
fn bending_forces_equal_brute_force() {
    let mut m = model(30.0, 30.0, true);
    let mut s = fluid(&m, 1.0, 21);
    with_capsule(&mut m, &mut s, 2.0, 15.0, 6.0, 40);
    m.capsules[0].bending_constant = 15.0;
    m.capsules[0].membrane = mechanopore_core::membranes::Membrane::Impermeable;
    let mut e = engine(m, s, 2);
    e.run(120).unwrap();
    assert_forces_are_the_oracles(&mut e, "impermeable ring with bending");
}

/// Two impermeable capsules side by side (one across the periodic seam): each keeps its own
/// fluid, and the reflections conserve momentum.
#[test]
fn two_impermeable_capsules() {
    use mechanopore_core::membranes::Membrane;
    let mut m = model(40.0, 20.0, true);
    let mut s = fluid(&m, 3.0, 31);
    with_capsule(&mut m, &mut s, 1.0, 10.0, 5.0, 32);
    with_capsule(&mut m, &mut s, 20.0, 10.0, 5.0, 32);
    for c in &mut m.capsules {
        c.membrane = Membrane::Impermeable;
        c.bending_constant = 5.0;
    }
    let mut e = engine(m, s, 2);
    e.set_dt(0.0005).unwrap();
    e.run(400).unwrap();
    e.set_dt(0.005).unwrap();
    let inside = |e: &mechanopore_core::Engine, c: usize| {
        let centre = e.model().capsules[c].centre_id;
        let mut ids = e.inside_capsule(c).unwrap();
        ids.retain(|&id| id != centre);
        ids
    };
    let start = [inside(&e, 0), inside(&e, 1)];
    let t0 = e.thermo();
    e.run(1000).unwrap();
    let t = e.thermo();
    assert!(start[0].len() > 150 && start[1].len() > 150);
    assert_eq!(inside(&e, 0), start[0]);
    assert_eq!(inside(&e, 1), start[1]);
    assert!((t.px - t0.px).abs() < 1e-9 && (t.py - t0.py).abs() < 1e-9);
    assert!(e.membrane_bounces().0 > 50);
}

/// The fused step tail (a step's kick, the next step's drift and its predictor in one pass
/// inside a `run`; `engine.rs`) is the three passes: an impermeable capsule with bending under
/// flow between walls, with binned fields every 7 steps (those steps end unfused), run as one
/// `run(300)` and as 300 `run(1)` (never fused), gives the same state, bounce count and field
/// sums bit for bit. The run bounces fluid off the membrane (whose records the tail must
/// predict again after the bounce-back) and rebuilds its list (which predicts again).
#[test]
fn the_fused_step_tail_is_the_separate_passes() {
    let (m, s) = flowing_impermeable_capsule(31);
    for threads in [1, 2] {
        let mut a = engine(m.clone(), s.clone(), threads);
        let mut b = engine(m.clone(), s.clone(), threads);
        for e in [&mut a, &mut b] {
            e.enable_fields(8, 4, 7).unwrap();
        }
        let r0 = a.list_rebuilds();
        a.run(300).unwrap();
        for _ in 0..300 {
            b.run(1).unwrap();
        }
        assert!(a.membrane_bounces().0 > 20, "{:?}", a.membrane_bounces());
        assert!(a.list_rebuilds() > r0 + 3, "the run rebuilt its list");
        assert_eq!(a.membrane_bounces(), b.membrane_bounces());
        assert_eq!(a.snapshot(), b.snapshot(), "{threads} threads");
        let (fa, fb) = (a.fields().unwrap(), b.fields().unwrap());
        assert_eq!(fa.samples, 42);
        assert_eq!(fa.samples, fb.samples);
        assert_eq!(fa.sums, fb.sums);
    }
}

/// The drift does the rebuild test's first pass as it goes, leaving out the bounce-back's
/// candidates (every particle in an impermeable ring's box), whose displacements the engine
/// adds once the bounce-back has moved them. A capsule and the fluid inside it, carried at
/// 8 rc/τ through resting fluid (so that the fast particles are candidates), keep a list
/// whose forces equal the brute-force oracle's at every step, and the list is rebuilt: a rule
/// that left the candidates out would not see them move, and would miss their new pairs.
#[test]
fn the_rebuild_test_counts_the_bounce_candidates() {
    use mechanopore_core::membranes::Membrane;
    let mut m = model(40.0, 30.0, true);
    m.sort_every = 1000;
    let mut s = fluid(&m, 3.0, 37);
    with_capsule(&mut m, &mut s, 20.0, 15.0, 6.0, 40);
    m.capsules[0].membrane = Membrane::Impermeable;
    for k in 0..s.len() {
        let (dx, dy) = (s.x[k] - 20.0, s.y[k] - 15.0);
        if dx * dx + dy * dy < 6.5 * 6.5 {
            s.vx[k] += 8.0;
        }
    }
    for steps_a_call in [1, 7] {
        let mut e = engine(m.clone(), s.clone(), 2);
        let r0 = e.list_rebuilds();
        for call in 0..40 / steps_a_call {
            e.run(steps_a_call).unwrap();
            assert_forces_are_the_oracles(&mut e, &format!("call {call} of {steps_a_call}"));
        }
        assert!(e.membrane_bounces().0 > 0);
        assert!(
            e.list_rebuilds() >= r0 + 2,
            "{} rebuilds",
            e.list_rebuilds() - r0
        );
    }
}
