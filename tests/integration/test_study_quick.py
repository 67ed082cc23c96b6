"""End to end: ``mechanopore study paper --quick`` (the small version of the paper's study).

Runs the whole pipeline once (about 2–4 minutes on 2 cores): quiescent references, developed
flows, the constriction series (W = 3.2, 4.8, 6.4 on the 0.4-scaled channel, one seed) and the
straight series, then the report. Checks that the outputs exist and that the numbers are sane.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mechanopore.analysis import strain as S

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")


@pytest.fixture(scope="module")
def quick_study(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("quick") / "study"
    cmd = [
        sys.executable,
        "-m",
        "mechanopore.cli",
        "study",
        "paper",
        "--quick",
        "--jobs",
        "2",
        "--out",
        str(out),
        "--no-progress",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1500)
    (out.parent / "cli.json").write_text(
        json.dumps({"code": proc.returncode, "stdout": proc.stdout, "stderr": proc.stderr})
    )
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    # exit 0, or 1 when a run failed (then the report still exists and says so)
    assert proc.returncode in (0, 1), proc.stderr[-3000:]
    return out


def _runs(study: Path) -> list[dict]:
    return json.loads((study / "study.json").read_text())["runs"]


@pytest.mark.heavy  # the quick study: about 4 min on one core
def test_report_and_files_exist(quick_study):
    """report.html, figures, tables and the claims table are written."""
    rep = quick_study / "report"
    html = (rep / "report.html").read_text()
    assert "<html" in html.lower() and len(html) > 20_000
    pngs = list((rep / "figures").glob("*.png"))
    assert len(pngs) >= 8, [p.name for p in pngs]
    assert all(p.stat().st_size > 5_000 for p in pngs)
    assert list((rep / "tables").glob("*.csv"))
    claims = json.loads((rep / "claims.json").read_text())
    assert len(claims) >= 8
    verdicts = {c["verdict"] for c in claims}
    assert verdicts <= {"holds", "does not hold", "inconclusive"}, verdicts


def test_all_runs_recorded(quick_study):
    """Every run of the study has a final status; none failed."""
    runs = _runs(quick_study)
    assert len(runs) == 6
    assert all(r["status"] in ("complete", "incomplete") for r in runs), runs


def test_incomplete_runs_are_said_and_change_the_exit_status(quick_study):
    """A run that did not reach its target is named on screen and makes the exit status 1;
    the closing line counts complete and incomplete runs apart."""
    cli = json.loads((quick_study.parent / "cli.json").read_text())
    runs = _runs(quick_study)
    incomplete = [r["name"] for r in runs if r["status"] == "incomplete"]
    complete = sum(r["status"] == "complete" for r in runs)
    assert f"{complete} complete, {len(incomplete)} incomplete" in cli["stdout"]
    if incomplete:
        assert cli["code"] == 1
        assert "incomplete runs" in cli["stderr"]
        assert all(name in cli["stderr"] for name in incomplete)
    else:
        assert cli["code"] == 0


def test_capsule_passes_the_constriction(quick_study):
    """The capsule passes every constriction, the narrowest (W = D/3) too: centroid beyond
    the constriction's end, the run complete (issue 9: with 60 000 steps the W = 3.2 transit
    stopped at x = 55.8, so the end-to-end test tested a capsule that never got through)."""
    widths = []
    for r in _runs(quick_study):
        if r["series"] != "constriction":
            continue
        z = np.load(quick_study / r["folder"] / "capsule.npz")
        cx = S.area_centroid(z["beads"])[..., 0]
        end = float(z["regions"][3])
        assert r["status"] == "complete" and cx[-1] > end, (r["name"], cx[-1], end)
        widths.append(r["params"]["constriction_width"])
    assert sorted(widths) == [3.2, 4.8, 6.4]


def test_quality_bounds(quick_study):
    """Area drift below 60 % (the n_A = 1 area term lets a squeezed capsule lose interior
    fluid, about 40–50 % here; a collapsed membrane would go beyond), wall crossings below
    5e-5 per particle-step (the quick channel's pressure drop is harsher than the paper's; the
    1e-6 limit of T-18 holds in the paper's straight channel), and none in the straight runs."""
    for r in _runs(quick_study):
        s = json.loads((quick_study / r["folder"] / "summary.json").read_text())
        assert s["area_drift_max"] < 0.6, (r["name"], s["area_drift_max"])
        assert s["wall_crossings_per_particle_step"] < 5e-5, r["name"]
        if r["series"] == "straight":
            assert s["wall_crossings_per_particle_step"] < 1e-6, r["name"]


def test_strain_signs(quick_study):
    """At the constriction entry the membrane is stretched at top and bottom (wall shear and
    squeeze) and compressed at the rear, for the middle width (front-anchored bonds, 2-rc
    window)."""
    run = next(r for r in _runs(quick_study) if r["params"]["constriction_width"] == 4.8)
    z = np.load(quick_study / run["folder"] / "capsule.npz")
    beads, l0 = z["beads"], float(z["l0_q"])
    res = S.windowed_strain(beads, l0, S.area_centroid(beads)[..., 0], window=2.0, anchor="angle")
    j = int(np.argmin(abs(res.centres - float(z["regions"][2]))))
    eps = res.strain[j]
    nc, q = eps.size, eps.size // 8
    top = eps[nc // 4 - q : nc // 4 + q].mean()
    bottom = eps[3 * nc // 4 - q : 3 * nc // 4 + q].mean()
    rear = eps[nc // 2 - q : nc // 2 + q].mean()
    assert top > 0 and bottom > 0, (top, bottom)
    assert rear < 0, rear


def test_runs_are_stamped_and_another_engine_version_is_not_done(quick_study, tmp_path):
    """Every run folder records this engine's trajectory version; rerun on a copy in which one
    run holds another version, the study does not count that run as done: its transit refuses
    the folder, and the run is reported failed with the reason (the others stay complete)."""
    import shutil

    from mechanopore import _core

    for r in _runs(quick_study):
        stamp = json.loads((quick_study / r["folder"] / "engine.json").read_text())
        assert stamp["trajectory_version"] == _core.TRAJECTORY_VERSION, r["name"]
    copy = tmp_path / "study"
    shutil.copytree(quick_study, copy)
    victim = next(r for r in _runs(copy) if r["status"] == "complete")
    (copy / victim["folder"] / "engine.json").write_text('{"trajectory_version": 99}')
    cmd = [sys.executable, "-m", "mechanopore.cli", "study", "paper", "--quick"]
    proc = subprocess.run(
        [*cmd, "--jobs", "1", "--out", str(copy), "--no-progress"],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    assert proc.returncode == 1, (proc.stdout[-2000:], proc.stderr[-2000:])
    after = {r["name"]: r for r in _runs(copy)}
    assert after[victim["name"]]["status"] == "failed"
    assert "trajectory version 99" in after[victim["name"]]["error"]
    before = {r["name"]: r["status"] for r in _runs(quick_study)}
    assert all(after[n]["status"] == s for n, s in before.items() if n != victim["name"])


def test_study_folder_holds_one_membrane(quick_study):
    """study.json names the membrane; the other membrane's study is refused in that folder
    (one line, exit status 2), and an unknown membrane too."""
    import json
    import subprocess
    import sys

    from mechanopore.studies.paper import StudyError, run_study, study_runs

    assert json.loads((quick_study / "study.json").read_text())["membrane"] == "permeable"
    with pytest.raises(StudyError, match="permeable membrane"):
        run_study(quick_study, quick=True, membrane="impermeable", report=False)
    runs = study_runs(quick=True, seeds=1, membrane="impermeable")
    assert {r.config["capsule"]["membrane"] for r in runs} == {"impermeable"}
    bent = study_runs(quick=True, seeds=1, membrane="impermeable", bending=20.0)
    assert {r.config["capsule"]["bending_constant"] for r in bent} == {20.0}
    # the same membrane with another bending constant is another model: refused too
    with pytest.raises(StudyError, match="k_b = 5"):
        run_study(quick_study, quick=True, bending=5.0, report=False)
    for args in (["--membrane", "impermeable"], ["--membrane", "leaky"]):
        res = subprocess.run(
            [sys.executable, "-m", "mechanopore.cli", "study", "paper", "--quick"]
            + ["--out", str(quick_study), "--no-progress", *args],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert res.returncode == 2, res.stderr
        assert "Traceback" not in res.stderr and "membrane" in res.stderr


def test_time_by_stage_is_recorded(quick_study):
    """study.json says where the time went (issue 11: "report the study's time per stage"):
    the transits' particle-steps are exactly those of the runs, each developed flow is counted
    once, and the CLI prints the stages."""
    info = json.loads((quick_study / "study.json").read_text())
    st = info["stages"]
    summaries = [
        json.loads((quick_study / r["folder"] / "summary.json").read_text()) for r in info["runs"]
    ]
    assert st["transit"]["particle_steps"] == sum(
        s["n_particles"] * s["transit_steps"] for s in summaries
    )
    assert st["transit"]["seconds"] == pytest.approx(sum(s["wall_time_s"] for s in summaries))
    # one flow per channel: 3 constriction widths and 3 straight forces, each made by one run
    made = [s for s in summaries if s["stages"]["flow_development"]["seconds"] > 0]
    assert len(made) == 6
    assert st["flow_development"]["seconds"] > 0 and st["report"]["seconds"] > 0
    cli = json.loads((quick_study.parent / "cli.json").read_text())
    assert "time by stage" in cli["stdout"] and "flow development" in cli["stdout"]
    # the study's time is the whole call: the runs, then the report (which the runs' part
    # alone left out); the CLI's last line says both
    assert info["wall_time_s"] >= info["runs_wall_time_s"] + st["report"]["seconds"] - 0.01
    assert info["runs_wall_time_s"] > 0
    line = next(x for x in cli["stdout"].splitlines() if x.startswith("study finished in"))
    assert "(runs " in line and ", report " in line, line
