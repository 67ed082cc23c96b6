//! The trajectories of `TRAJECTORY_VERSION`, pinned: the fingerprints (FNV-1a over every bit of
//! the state and the virial) of 200-step runs in four modes, on 1 and 2 threads, in both pair
//! precisions (`integrator.pair_precision` double, the default, and mixed). A change that
//! alters them must bump `mechanopore_core::TRAJECTORY_VERSION` and pin the new values here,
//! so that finished runs and caches of the old engine are not reused as if they were the new
//! one's (see `docs/decisions.md`).
//!
//! The fixtures draw their initial velocities with `ln` and `cos` from the platform's libm, so
//! the pinned values hold where those are glibc's (x86-64 Linux, the project's machines).

mod common;

use mechanopore_core::model::PairPrecision;
use mechanopore_core::TRAJECTORY_VERSION;

/// (version, [(mode, fingerprint)]) — the values of version 4, the list's rebuild rule from the
/// middle of the displacements (the rebuilds fall at other steps, so the arrays are sorted and
/// the pairs summed in another order). Version 3 (the Verlet list) had dpd
/// 0x64c7_03a6_0768_978d, fdpd 0x8763_baed_c033_1322, fdpd-walls 0xdfbe_5b71_43c4_52c0, capsule
/// 0x14ff_999e_45f8_7974; versions 1 and 2 had dpd 0x3b47_0a67_c0e9_9940, fdpd
/// 0x10ae_2765_51d1_e35b, fdpd-walls 0x3e7e_1274_2090_6643, capsule 0x6f1f_5864_2c55_db13.
const PINNED: (u32, [(&str, u64); 4]) = (
    4,
    [
        ("dpd", 0x1913_dd66_5856_d8db),
        ("fdpd", 0x9138_63e3_95fe_ea9e),
        ("fdpd-walls", 0xc073_31ec_5994_8f46),
        ("capsule", 0xbb51_b0fc_ef00_0d99),
    ],
);

/// The same runs with the f32 pair kernel (`pairs/mixed.rs`), pinned when it was added
/// (version 3: dpd 0x96de_2801_d766_ef97, fdpd 0x5e14_6d79_acc0_5c85, fdpd-walls
/// 0xcdab_c50f_d34d_62dd, capsule 0x617b_c6be_a501_92fa) and again at version 4.
const PINNED_MIXED: (u32, [(&str, u64); 4]) = (
    4,
    [
        ("dpd", 0x7506_0930_3386_020b),
        ("fdpd", 0xad67_6e42_7294_ed45),
        ("fdpd-walls", 0x60d0_e6e6_9b86_972d),
        ("capsule", 0x2a3d_2855_8559_cf6e),
    ],
);

#[test]
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
fn trajectories_are_those_of_the_pinned_version() {
    for (precision, pinned) in [
        (PairPrecision::Double, PINNED),
        (PairPrecision::Mixed, PINNED_MIXED),
    ] {
        assert_eq!(
            pinned.0, TRAJECTORY_VERSION,
            "TRAJECTORY_VERSION was bumped: pin the new fingerprints here"
        );
        for threads in [1, 2] {
            for (mode, want) in pinned.1 {
                let got = common::fingerprint_run_in(precision, mode, threads, 200);
                assert_eq!(
                    got, want,
                    "{mode} {precision:?} on {threads} threads: fingerprint {got:016x}, pinned \
                     {want:016x}. The trajectories changed: if that is intended, bump \
                     TRAJECTORY_VERSION and pin the new values"
                );
            }
        }
    }
}
