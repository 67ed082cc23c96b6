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
        let (fx, fy, tq) = e.evaluate_forces();
        let (bx, by, bt) = e.evaluate_forces_bruteforce();
        assert!(max_rel_diff(&fx, &bx) < 1e-12, "fx bonded={bonded}");
        assert!(max_rel_diff(&fy, &by) < 1e-12, "fy bonded={bonded}");
        assert!(max_rel_diff(&tq, &bt) < 1e-12, "tq bonded={bonded}");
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
