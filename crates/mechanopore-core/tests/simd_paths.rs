//! The pair evaluator's paths (scalar, AVX2, AVX-512; `mechanopore_core::pairs::SimdPath`) give
//! bitwise the same trajectories: the fingerprints of 200-step runs in every mode of
//! `common::fingerprint_run`, in both pair precisions (double and mixed), on each path this CPU
//! has, forced in turn with `set_simd_path`. `tests/fingerprint.rs` pins the default (best)
//! path's values; this file checks that the others agree with it, and that `MECHANOPORE_SIMD`
//! selects the path.

mod common;

use mechanopore_core::model::PairPrecision;
use mechanopore_core::pairs::{self, SimdPath};
use std::sync::Mutex;

/// The forced path is process-wide: the tests of this file take turns.
static TURN: Mutex<()> = Mutex::new(());

fn supported() -> Vec<SimdPath> {
    SimdPath::ALL
        .into_iter()
        .filter(|p| p.supported())
        .collect()
}

#[test]
fn every_path_gives_the_same_trajectories() {
    let _turn = TURN.lock().unwrap_or_else(|e| e.into_inner());
    let paths = supported();
    eprintln!("paths: {paths:?}");
    let cases = PairPrecision::ALL
        .into_iter()
        .flat_map(|p| common::FINGERPRINT_MODES.map(|m| (p, m)));
    for (precision, mode) in cases {
        let mut seen: Vec<(SimdPath, usize, u64)> = Vec::new();
        for &path in &paths {
            assert_eq!(pairs::set_simd_path(Some(path)), path);
            assert_eq!(pairs::have_avx2(), path >= SimdPath::Avx2);
            // one thread on every path; two on the lowest and the highest (the strips' order)
            let threads: &[usize] = if path == paths[0] || Some(&path) == paths.last() {
                &[1, 2]
            } else {
                &[1]
            };
            for &t in threads {
                seen.push((path, t, common::fingerprint_run_in(precision, mode, t, 200)));
            }
        }
        pairs::set_simd_path(None);
        let (p0, t0, f0) = seen[0];
        for &(p, t, f) in &seen[1..] {
            assert_eq!(
                f, f0,
                "{mode} {precision:?}: {p:?} on {t} threads gives {f:016x}, {p0:?} on {t0} gives \
                 {f0:016x}"
            );
        }
    }
}

/// A path the CPU lacks is never taken: asking for it gives the best one below it.
#[test]
fn forcing_is_lowered_to_the_cpu() {
    let _turn = TURN.lock().unwrap_or_else(|e| e.into_inner());
    let best = pairs::best_simd_path();
    for p in SimdPath::ALL {
        assert_eq!(pairs::set_simd_path(Some(p)), p.min(best));
    }
    assert_eq!(pairs::set_simd_path(None), pairs::simd_path());
}

/// `MECHANOPORE_SIMD` picks the path: the test runs itself in a child process per value
/// (the variable is read once per process).
#[test]
fn environment_variable_selects_the_path() {
    const EXPECT: &str = "MECHANOPORE_SIMD_TEST_EXPECT";
    if let Ok(want) = std::env::var(EXPECT) {
        // the child: no override, so the environment's choice
        assert_eq!(pairs::simd_path().name(), want);
        return;
    }
    let best = pairs::best_simd_path();
    let exe = std::env::current_exe().expect("test binary");
    for (value, want) in [
        ("scalar", SimdPath::Scalar),
        ("avx2", SimdPath::Avx2.min(best)),
        ("AVX512", best),
        ("", best),
        ("bogus", best),
    ] {
        let out = std::process::Command::new(&exe)
            .args(["--exact", "environment_variable_selects_the_path"])
            .env("MECHANOPORE_SIMD", value)
            .env(EXPECT, want.name())
            .output()
            .expect("child test");
        assert!(
            out.status.success(),
            "MECHANOPORE_SIMD={value:?}: {}",
            String::from_utf8_lossy(&out.stdout)
        );
        // the filter matched the test (it did not pass by running nothing)
        assert!(String::from_utf8_lossy(&out.stdout).contains("1 passed"));
    }
}
