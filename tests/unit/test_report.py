"""Unit tests for mechanopore.report on a synthetic study folder (no simulation runs)."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from PIL import Image
from synthetic_study import make_synthetic_study

from mechanopore.report import build_report, load_study, mean_ci
from mechanopore.report.animation import animate_run
from mechanopore.report.claims import (
    VERDICTS,
    build_claims,
    categorical,
    combine,
    greater,
    sign,
)
from mechanopore.report.data import RunRecord, Stat
from mechanopore.report.figures import FIGURES
from mechanopore.report.provenance import c_decisions

CLAIM_IDS = {
    "strain_sign",
    "max_strain_W12",
    "mean_positive_strain_W12",
    "pore_density_W12",
    "exit_shape_W8",
    "exit_shape_W12",
    "exit_shape_W16",
    "speed_entry_exit",
    "straight_shape_f0.04",
    "straight_shape_f0.08",
    "straight_shape_f0.2",
    "straight_shape_f0.5",
    "straight_steady_egg_f0.06",
    "straight_constant_speed",
    "strain_persistence",
    "reynolds",
}


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = make_synthetic_study(tmp_path_factory.mktemp("study"), frame_dt=1.0)
    html = build_report(root, animation_frames=4, dpi=50)
    return root, html


@pytest.fixture(scope="module")
def study(built):
    return load_study(built[0])


def test_html_is_self_contained(built):
    root, html = built
    assert html == root / "report" / "report.html"
    text = html.read_text(encoding="utf-8")
    assert text.count("data:image/png;base64,") == len(FIGURES)
    for section in (
        "Claims of the paper",
        "Quality checks",
        "Provenance",
        "[C] decisions",
        "Methods and conventions",
        "wall time",
    ):
        assert section in text
    assert "<img alt='fig04_flow'" in text
    assert "synthetic study" in text  # the synthetic flag is shown


def test_figures_exist_and_decode(built):
    root, _ = built
    for fid, _fn in FIGURES:
        png = root / "report" / "figures" / f"{fid}.png"
        assert png.is_file(), fid
        assert png.stat().st_size > 5000, fid
        with Image.open(png) as im:
            im.load()
            assert im.size[0] > 200 and im.size[1] > 100
            # not a blank canvas: several distinct colours
            assert len(im.convert("RGB").getcolors(maxcolors=1 << 20) or []) > 20, fid


def test_tables_exist_and_are_not_trivial(built):
    root, _ = built
    tables = root / "report" / "tables"
    expected = [
        "fig04_flow_field",
        "fig05_straight_shapes",
        "fig06_snapshots",
        "fig06_speed",
        "fig07_snapshots",
        "fig08_entry_contours",
        "fig09_strain_vs_index",
        "fig10_shape_contours",
        "fig11_avg_positive_strain",
        "fig12_pore_fit_curve",
        "fig13_pore_density",
        "fig14_max_strain",
        "fig15_speed",
        "fig16_quality",
        "runs",
        "quality",
        "claims",
        "decisions",
        "zone_speeds",
    ]
    for name in expected:
        df = pd.read_csv(tables / f"{name}.csv")
        assert len(df) > 0, name
    runs = pd.read_csv(tables / "runs.csv")
    assert len(runs) == 14  # every study.json entry, failed and pending included
    st = dict(zip(runs["name"], runs["status"], strict=True))
    assert st["W12_s3"] == "failed" and st["W12_s4"] == "pending"
    fig11 = pd.read_csv(tables / "fig11_avg_positive_strain.csv")
    assert set(fig11["width"].dropna()) == {8.0, 12.0, 16.0}
    assert {"x", "x_um", "mean", "lo", "hi", "n"} <= set(fig11.columns)
    np.testing.assert_allclose(fig11["x_um"], 0.5 * fig11["x"])
    q = pd.read_csv(tables / "quality.csv")
    assert "flags" in q and (q["run"] == "W12_s4").any()
    # the first screen's groups: one row per width and force, finite Ca and physical speeds
    g = pd.read_csv(tables / "groups.csv")
    widths = g[g["series"] == "constriction"]
    assert set(widths["W (rc)"]) == {8.0, 12.0, 16.0}
    np.testing.assert_allclose(widths["W/Dc"], widths["W (rc)"] / 24.0)
    assert np.isfinite(widths["Ca_eta"]).all() and (widths["inlet speed (mm/s)"] > 0).all()
    # the same flux through the narrow section: speed ratio H/W
    np.testing.assert_allclose(
        widths["constriction speed (mm/s)"] / widths["inlet speed (mm/s)"], 40.0 / widths["W (rc)"]
    )
    html = (root / "report" / "report.html").read_text()
    assert "Dimensionless groups and physical units" in html


def test_claims_json_has_all_rows_with_valid_verdicts(built):
    root, _ = built
    data = json.loads((root / "report" / "claims.json").read_text())
    assert isinstance(data, list)
    ids = {c["id"] for c in data}
    assert ids == CLAIM_IDS
    for c in data:
        assert c["verdict"] in VERDICTS, c
        assert c["paper"] and c["ours"] and c["why"], c
    by_id = {c["id"]: c for c in data}
    # the synthetic capsule is an ellipse at the exit, never a parachute: an honest "no"
    assert by_id["exit_shape_W8"]["verdict"] == "does not hold"
    # two seeds of a steady synthetic egg at f = 0.06
    assert by_id["straight_steady_egg_f0.06"]["verdict"] == "holds"
    # single-seed straight runs are never given a verdict
    assert by_id["straight_shape_f0.2"]["verdict"] == "inconclusive"
    assert "single seed" in by_id["straight_shape_f0.2"]["why"]
    csv = pd.read_csv(root / "report" / "tables" / "claims.csv")
    assert set(csv["id"]) == CLAIM_IDS


def test_animations_for_every_complete_constriction_run(built, study):
    root, _ = built
    names = [r.name for r in study.complete("constriction")]
    assert len(names) == 6
    anim = root / "report" / "animations"
    for n in names:
        files = list(anim.glob(f"{n}.*"))
        assert len(files) == 1, n
        f = files[0]
        assert f.stat().st_size > 1000
        head = f.read_bytes()[:12]
        assert (b"ftyp" in head) if f.suffix == ".mp4" else head.startswith(b"GIF8")
    assert not list(anim.glob("W12_s3.*"))  # the failed run is not animated


@pytest.mark.parametrize("fmt", ["mp4", "gif"])
def test_animation_keeps_dotted_run_names(study, tmp_path, fmt):
    run = study.by_width(12.0)[0].run
    out = animate_run(run, tmp_path / "W4.8_s1", max_frames=2, fmt=fmt)
    assert out.name == f"W4.8_s1.{fmt}" and out.stat().st_size > 1000
    if fmt == "mp4":
        assert b"ftyp" in out.read_bytes()[:12]
    else:
        with Image.open(out) as im:
            assert im.n_frames == 2


def test_failed_and_missing_runs_are_listed_not_aggregated(study):
    rec = {r.name: r for r in study.records}
    assert rec["W12_s4"].run is None and "FileNotFoundError" in rec["W12_s4"].error
    assert rec["W12_s3"].metrics is not None and not rec["W12_s3"].ok
    assert [r.seed for r in study.by_width(12.0)] == [1, 2]
    assert math.isnan(rec["W12_s3"].scalars["eps_pos_entry"])
    # an "incomplete" run (capsule stopped by the step limit) is analysed up to where it got
    assert RunRecord({"status": "incomplete"}, metrics={}).ok
    assert not RunRecord({"status": "failed"}, metrics={}).ok


def test_single_seed_study_is_inconclusive(tmp_path):
    root = make_synthetic_study(
        tmp_path,
        widths=(8.0, 12.0, 16.0),
        seeds=(1,),
        forces=(),
        steady_seeds=(1,),
        include_failed=False,
        frame_dt=1.5,
    )
    claims = build_claims(load_study(root))
    assert {c.id for c in claims} == CLAIM_IDS
    for c in claims:
        assert c.verdict in VERDICTS
        if c.id != "reynolds":  # Re is a property of the flow, judged by its range
            assert c.verdict == "inconclusive", (c.id, c.verdict)
    missing = {c.id: c for c in claims}["straight_shape_f0.5"]
    assert missing.ours == "no run"


def test_mean_ci():
    s = mean_ci([1.0, 2.0, 3.0, float("nan"), None])
    assert s.n == 3 and s.mean == pytest.approx(2.0) and s.std == pytest.approx(1.0)
    assert s.half == pytest.approx(4.302652729911275 / math.sqrt(3))
    one = mean_ci([5.0])
    assert one.n == 1 and math.isnan(one.half) and "single seed" in one.text()
    assert mean_ci([]).text() == "no data"


def _stat(mean, half, n=3):
    return Stat(mean, half, half, n)


def test_verdict_rules():
    assert greater(_stat(10, 1), _stat(5, 1)) == "holds"
    assert greater(_stat(5, 1), _stat(10, 1)) == "does not hold"
    assert greater(_stat(10, 3), _stat(8, 3)) == "inconclusive"  # CIs overlap
    assert greater(Stat(10, math.nan, math.nan, 1), _stat(5, 1)) == "inconclusive"
    assert sign(_stat(-2, 1), positive=False) == "holds"
    assert sign(_stat(2, 1), positive=False) == "does not hold"
    assert sign(_stat(0.5, 1), positive=True) == "inconclusive"
    assert categorical(["egg", "egg"], {"egg"}) == "holds"
    assert categorical(["ellipse", "bullet"], {"egg"}) == "does not hold"
    assert categorical(["egg", "ellipse"], {"egg"}) == "inconclusive"
    assert categorical(["egg"], {"egg"}) == "inconclusive"  # one seed
    assert combine(["holds", "holds"]) == "holds"
    assert combine(["holds", "inconclusive"]) == "inconclusive"
    assert combine(["holds", "does not hold", "inconclusive"]) == "does not hold"
    assert combine([]) == "inconclusive"


def test_c_decisions_from_config():
    rows = {r["field"]: r for r in c_decisions({"wall": {"alpha": 2.0}})}
    assert rows["wall.alpha"]["value"] == 2.0 and rows["wall.alpha"]["source"] == "run config"
    assert rows["integrator.lambda"]["value"] == 0.5  # default, reported as such
    assert "default" in rows["integrator.lambda"]["source"]
    assert c_decisions(None) == []


def test_animations_drawn_in_workers_are_the_ones_drawn_here(built, tmp_path):
    """The pool of animation workers (default: one per CPU, here two) and the report's own
    process draw the same files, listed in the runs' order, and the pool leaves no process
    behind."""
    import multiprocessing
    import shutil

    root, _ = built
    serial = tmp_path / "serial"
    shutil.copytree(root, serial, ignore=shutil.ignore_patterns("report"))
    build_report(serial, animation_frames=4, dpi=50, jobs=1)
    pooled = tmp_path / "pooled"
    shutil.copytree(root, pooled, ignore=shutil.ignore_patterns("report"))
    build_report(pooled, animation_frames=4, dpi=50, jobs=2)
    assert not multiprocessing.active_children()

    def listed(folder):
        page = (folder / "report" / "report.html").read_text(encoding="utf-8")
        return [n for n in ("W8_s1", "W8_s2", "W12_s1", "W12_s2", "W16_s1", "W16_s2") if n in page]

    assert listed(serial) == listed(pooled) and len(listed(serial)) == 6
    names = sorted(p.name for p in (serial / "report" / "animations").iterdir())
    assert names == sorted(p.name for p in (pooled / "report" / "animations").iterdir())
    assert len(names) == 6
    for n in names:
        a = (serial / "report" / "animations" / n).read_bytes()
        b = (pooled / "report" / "animations" / n).read_bytes()
        assert a == b, n
    summary = (pooled / "report" / "report.html").read_text(encoding="utf-8")
    assert "in 2 processes, beside the loading and the figures" in summary


def test_an_animation_that_fails_leaves_no_file(study, tmp_path, monkeypatch):
    """The frames are written under a temporary name and renamed when complete: a failure (or
    an interrupt) while writing leaves neither a half-written file nor the temporary one."""
    import mechanopore.report.animation as animation

    def broken(images, out, use_mp4, fps):
        out.write_bytes(b"half")
        raise OSError("disk full")

    monkeypatch.setattr(animation, "_write", broken)
    run = study.by_width(12.0)[0].run
    with pytest.raises(OSError, match="disk full"):
        animate_run(run, tmp_path / "W12_s1", max_frames=2, fmt="gif")
    assert list(tmp_path.iterdir()) == []


def test_report_jobs_must_be_a_positive_integer(built):
    with pytest.raises(ValueError, match="jobs must be an integer >= 1, got 0"):
        build_report(built[0], animation_frames=2, dpi=50, jobs=0)


def test_a_foreseen_run_the_study_cannot_load_gets_no_animation(built, tmp_path):
    """The workers start on the runs study.json lists as complete constriction runs, before the
    study is loaded; one whose files then turn out unreadable is not kept by the study, so
    it gets no animation (and no file), as when the animations are drawn after the loading."""
    import shutil

    root, _ = built
    folder = tmp_path / "study"
    shutil.copytree(root, folder, ignore=shutil.ignore_patterns("report"))
    (folder / "runs" / "W8_s2" / "capsule.npz").unlink()
    build_report(folder, animation_frames=4, dpi=50, jobs=2)
    names = sorted(p.name for p in (folder / "report" / "animations").iterdir())
    assert len(names) == 5 and not any(n.startswith("W8_s2") for n in names)
    assert not list((folder / "report" / "animations").glob(".*"))
