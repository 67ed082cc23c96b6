"""The paper's claims (physics.md §9, last paragraph, and two more from the paper), each checked
against the study with seed statistics and an explicit verdict.

Verdict rules (never forced):

* A quantity is summarised per group (width or body force) by its seed mean and Student-t 95 %
  CI (:func:`~mechanopore.report.data.mean_ci`).  A group with fewer than ``min_seeds`` seeds
  (default 2) has no CI, and any comparison that needs it is **inconclusive** — the point values
  are still reported, and the "why" says whether they agree with the paper.
* "A > B" **holds** when the CIs do not overlap in the paper's direction (lo_A > hi_B), **does not
  hold** when they do not overlap in the opposite direction (hi_A < lo_B), and is **inconclusive**
  otherwise.  A sign ("A < 0") holds when the CI lies wholly on the paper's side of zero.
  Thresholds ("CV < 5 %") hold when the whole CI is on the paper's side.
* Shape classes: with ≥ ``min_seeds`` seeds, **holds** when every seed gets an accepted class,
  **does not hold** when none does, **inconclusive** when the seeds split.
* A compound claim (several widths, several parts) holds when every part holds, does not hold
  when any part does not hold, and is inconclusive otherwise.
* The Reynolds number is a property of the developed flow (one flow per channel, shared by the
  seeds), so it is checked by its range over the runs, not by a seed CI.
* Missing data (no run for a width or force) make a claim inconclusive, saying what is missing.

Widths: the paper's 8, 12, 16 rc when present; otherwise, with exactly three widths, the
narrowest / middle / widest stand in for them (the row says so).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import pandas as pd

from mechanopore.report.data import RunRecord, Stat, Study, mean_ci

__all__ = ["VERDICTS", "Claim", "build_claims", "claims_frame"]

VERDICTS = ("holds", "does not hold", "inconclusive")
HOLDS, FAILS, UNSURE = VERDICTS
PAPER_WIDTHS = (8.0, 12.0, 16.0)
SPEED_TOL = 0.05


@dataclass
class Claim:
    id: str
    claim: str
    paper: str
    ours: str
    verdict: str
    why: str
    figure: str
    n_min: int

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def no_run(cls, cid: str, label: str, paper: str, why: str, figure: str) -> Claim:
        """A claim with no run to judge it: inconclusive."""
        return cls(cid, label, paper, "no run", UNSURE, why, figure, 0)


# --------------------------------------------------------------------------------------------
# verdict primitives
# --------------------------------------------------------------------------------------------


def _enough(*stats: Stat, min_seeds: int) -> bool:
    return all(s.n >= min_seeds and math.isfinite(s.half) for s in stats)


def greater(a: Stat, b: Stat, min_seeds: int = 2) -> str:
    """Verdict of "a > b" (CI separation)."""
    if a.n == 0 or b.n == 0:
        return UNSURE
    if not _enough(a, b, min_seeds=min_seeds):
        return UNSURE
    if a.lo > b.hi:
        return HOLDS
    if a.hi < b.lo:
        return FAILS
    return UNSURE


def sign(s: Stat, positive: bool, min_seeds: int = 2) -> str:
    """Verdict of "s > 0" (``positive``) or "s < 0"."""
    if not _enough(s, min_seeds=min_seeds):
        return UNSURE
    lo, hi = s.lo, s.hi
    if positive:
        return HOLDS if lo > 0 else FAILS if hi < 0 else UNSURE
    return HOLDS if hi < 0 else FAILS if lo > 0 else UNSURE


def below(s: Stat, limit: float, min_seeds: int = 2) -> str:
    """Verdict of "s < limit"."""
    if not _enough(s, min_seeds=min_seeds):
        return UNSURE
    return HOLDS if s.hi < limit else FAILS if s.lo > limit else UNSURE


def combine(verdicts: Sequence[str]) -> str:
    if not verdicts:
        return UNSURE
    if any(v == FAILS for v in verdicts):
        return FAILS
    if all(v == HOLDS for v in verdicts):
        return HOLDS
    return UNSURE


def categorical(classes: Sequence[str | None], accepted: set[str], min_seeds: int = 2) -> str:
    vals = [c for c in classes if c]
    if len(vals) < min_seeds:
        return UNSURE
    hits = sum(c in accepted for c in vals)
    if hits == len(vals):
        return HOLDS
    if hits == 0:
        return FAILS
    return UNSURE


def _point_order(a: Stat, b: Stat) -> str:
    if a.n == 0 or b.n == 0 or not (math.isfinite(a.mean) and math.isfinite(b.mean)):
        return "no data"
    return "agrees" if a.mean > b.mean else "disagrees"


# --------------------------------------------------------------------------------------------
# width mapping
# --------------------------------------------------------------------------------------------


def _width_map(study: Study) -> tuple[dict[float, float | None], str]:
    """Paper width -> study width (None if absent) and a note when ranks stand in."""
    ws = study.widths()
    out: dict[float, float | None] = {}
    for pw in PAPER_WIDTHS:
        out[pw] = next((w for w in ws if abs(w - pw) < 1e-6), None)
    if any(v is None for v in out.values()) and len(ws) == 3:
        out = dict(zip(PAPER_WIDTHS, ws, strict=True))
        return out, f" (widths {ws} stand in for 8/12/16 by rank)"
    return out, ""


def _stat(recs: Sequence[RunRecord], key: str) -> Stat:
    return mean_ci(r.scalars.get(key) for r in recs)


def _wl(w: float) -> str:
    return f"W={w:g}"


# --------------------------------------------------------------------------------------------
# the claims
# --------------------------------------------------------------------------------------------


def _claim_sign(study: Study, min_seeds: int) -> Claim:
    wmap, note = _width_map(study)
    parts, texts, fails, unsure = [], [], [], []
    for w in [v for v in wmap.values() if v is not None]:
        recs = study.by_width(w)
        stats = {s: _stat(recs, f"strain_{s}_entry") for s in ("front", "top", "rear", "bottom")}
        want = {"front": False, "rear": False, "top": True, "bottom": True}
        vs = {s: sign(stats[s], want[s], min_seeds) for s in stats}
        parts += list(vs.values())
        fails += [f"{_wl(w)} {s}" for s, v in vs.items() if v == FAILS]
        unsure += [f"{_wl(w)} {s}" for s, v in vs.items() if v == UNSURE]
        texts.append(
            f"{_wl(w)}: front {stats['front'].text(100, '%')}, top {stats['top'].text(100, '%')}, "
            f"rear {stats['rear'].text(100, '%')}, bottom {stats['bottom'].text(100, '%')}"
        )
    v = combine(parts) if parts else UNSURE
    if not parts:
        why = "no constriction run reached the entry"
    elif v == HOLDS:
        why = "every sector mean has the paper's sign with its 95 % CI clear of zero" + note
    elif v == FAILS:
        why = "opposite sign (CI clear of zero) in: " + ", ".join(fails) + note
    else:
        why = (
            "CI includes zero (or single seed) for: "
            + ", ".join(unsure)
            + "; the other sectors have the paper's sign"
            + note
        )
    return Claim(
        "strain_sign",
        "Strain negative at front and rear, positive at top and bottom (entry)",
        "“The strain in all three cases is negative in the front and back and is positive at the "
        "top and bottom.” (Fig. 9)",
        "; ".join(texts) or "no data",
        v,
        why,
        "fig09_strain_vs_index",
        _nmin(study, wmap),
    )


def _nmin(study: Study, wmap: dict[float, float | None]) -> int:
    ns = [len(study.by_width(w)) for w in wmap.values() if w is not None]
    return min(ns) if ns else 0


def _claim_mid_largest(
    study: Study,
    min_seeds: int,
    cid: str,
    key: str,
    label: str,
    paper: str,
    fig: str,
    scale: float,
    unit: str,
    extra: Callable[[float], str] | None = None,
) -> Claim:
    wmap, note = _width_map(study)
    mid = wmap[12.0]
    others = [wmap[8.0], wmap[16.0]]
    stats = {w: _stat(study.by_width(w), key) for w in wmap.values() if w is not None}
    ours = "; ".join(f"{_wl(w)}: {s.text(scale, unit)}" for w, s in stats.items())
    if extra:
        ours += "; " + "; ".join(extra(w) for w in stats)
    if mid is None or all(o is None for o in others):
        return Claim(
            cid,
            label,
            paper,
            ours or "no data",
            UNSURE,
            "need the intermediate width and at least one other width" + note,
            fig,
            _nmin(study, wmap),
        )
    vs = [greater(stats[mid], stats[o], min_seeds) for o in others if o is not None]
    v = combine(vs)
    pts = [
        f"{_wl(mid)} > {_wl(o)}: {_point_order(stats[mid], stats[o])}"
        for o in others
        if o is not None
    ]
    if v == HOLDS:
        why = f"{_wl(mid)} exceeds the other widths with non-overlapping 95 % CIs" + note
    elif v == FAILS:
        why = f"another width is larger than {_wl(mid)} with non-overlapping CIs" + note
    elif min(stats[w].n for w in stats) < min_seeds:
        why = (
            f"single seed in a group: no CI; point values ({'; '.join(pts)} with the paper)" + note
        )
    else:
        why = f"CIs overlap; point values ({'; '.join(pts)} with the paper)" + note
    return Claim(cid, label, paper, ours, v, why, fig, _nmin(study, wmap))


def _claim_exit_shape(
    study: Study, min_seeds: int, pw: float, accepted: set[str], paper: str
) -> Claim:
    wmap, note = _width_map(study)
    w = wmap.get(pw)
    cid = f"exit_shape_W{pw:g}"
    label = f"W = {pw:g} exits as a {'/'.join(sorted(accepted))}"
    if w is None:
        return Claim.no_run(
            cid, label, paper, f"no complete run at W = {pw:g}", "fig10_shapes_events"
        )
    recs = study.by_width(w)
    classes = [r.scalars.get("shape_exit") for r in recs]
    v = categorical(classes, accepted, min_seeds)
    got = ", ".join(f"seed {r.seed}: {c}" for r, c in zip(recs, classes, strict=True))
    if v == HOLDS:
        why = "every seed's exit contour is classified as the paper's shape" + note
    elif v == FAILS:
        why = "no seed's exit contour gets the paper's class" + note
    elif len([c for c in classes if c]) < min_seeds:
        why = f"fewer than {min_seeds} seeds reached the exit" + note
    else:
        why = "the seeds split between classes" + note
    return Claim(cid, label, paper, got or "no data", v, why, "fig10_shapes_events", len(recs))


def _claim_speed(study: Study, min_seeds: int) -> Claim:
    wmap, note = _width_map(study)
    zones = ("inlet", "converging", "entering", "constriction", "exit", "diverging")
    parts, texts, reasons = [], [], []
    for w in [v for v in wmap.values() if v is not None]:
        recs = study.by_width(w)
        st = {z: _stat(recs, f"u_{z}") for z in zones}
        ent, ext = st["entering"], st["exit"]
        if ent.n == 0 or ext.n == 0:
            parts.append(UNSURE)
            reasons.append(f"{_wl(w)}: entry or exit not traversed")
            continue
        others = [z for z in zones if z not in ("entering", "exit") and st[z].n > 0]
        vs = [greater(ext, ent, min_seeds)]
        vs += [greater(st[z], ent, min_seeds) for z in others]
        vs += [greater(ext, st[z], min_seeds) for z in others]
        # point ordering required for "holds"
        order_ok = all(st[z].mean > ent.mean and st[z].mean < ext.mean for z in others)
        v = combine(vs)
        if v == HOLDS and not order_ok:
            v = UNSURE
        parts.append(v)
        slow = min((z for z in zones if st[z].n), key=lambda z: st[z].mean)
        fast = max((z for z in zones if st[z].n), key=lambda z: st[z].mean)
        reasons.append(f"{_wl(w)}: slowest zone {slow}, fastest {fast}")
        texts.append(f"{_wl(w)}: " + ", ".join(f"{z} {st[z].text(1, '', 3)}" for z in zones))
    v = combine(parts) if parts else UNSURE
    base = "; ".join(reasons)
    why = (
        {
            HOLDS: "entering is significantly the slowest zone and exit the fastest — ",
            FAILS: "a zone is significantly slower than entering or faster than exit — ",
            UNSURE: "not separated at 95 % (or a single seed) — ",
        }[v]
        + base
        + note
    )
    return Claim(
        "speed_entry_exit",
        "Capsule slowest entering the constriction, fastest at its exit",
        "“lower velocity in the inlet and converging region of the channel and higher velocity at "
        "the exit of the constriction” (Fig. 7)",
        "zone speeds (rc/τ, first passage): " + " | ".join(texts) if texts else "no data",
        v,
        why,
        "fig15_speed",
        _nmin(study, wmap),
    )


def _claim_straight_shape(
    study: Study, min_seeds: int, f: float, accepted: set[str], paper: str, cid: str | None = None
) -> Claim:
    cid = cid or f"straight_shape_f{f:g}"
    label = f"Straight channel, f = {f:g}: {' or '.join(sorted(accepted))}"
    fs = study.nearest_force(f)
    if fs is None:
        return Claim.no_run(
            cid, label, paper, f"no complete straight run at f = {f:g}", "fig05_straight_shapes"
        )
    recs = study.by_force(fs)
    classes = [r.scalars.get("shape_steady") for r in recs]
    v = categorical(classes, accepted, min_seeds)
    fr = mean_ci(r.scalars.get("steady_class_fraction") for r in recs)
    tay = _stat(recs, "taylor_steady")
    got = ", ".join(f"seed {r.seed}: {c}" for r, c in zip(recs, classes, strict=True))
    got += f"; Taylor D {tay.text(1, '', 3)}; same class in {fr.text(100, '%')} of 4 segments"
    if v == HOLDS:
        why = "the transit-averaged contour of every seed gets the paper's class"
    elif v == FAILS:
        why = "no seed gets the paper's class"
    elif not any(classes):
        why = "no transit-averaged contour (the run travelled less than 2 R0 of [r1, r4])"
    elif len([c for c in classes if c]) < min_seeds:
        why = (
            "single seed: "
            + ("class agrees" if any(c in accepted for c in classes) else "class differs")
            + " (no replicate)"
        )
    else:
        why = "the seeds split between classes"
    return Claim(cid, label, paper, got, v, why, "fig05_straight_shapes", len(recs))


def _claim_constant_speed(study: Study, min_seeds: int) -> Claim:
    cid, label = "straight_constant_speed", "Straight channel, f = 0.06: constant speed"
    paper = "“it is observed that it is transported at constant speed” (Fig. 6)"
    fs = study.nearest_force(0.06)
    if fs is None:
        return Claim.no_run(
            cid, label, paper, "no complete straight run at f = 0.06", "fig06_straight_snapshots"
        )
    recs = study.by_force(fs)
    cv = _stat(recs, "speed_cv")
    tr = _stat(recs, "speed_trend")
    u = _stat(recs, "u_transit")
    v_cv = below(cv, SPEED_TOL, min_seeds)
    if _enough(tr, min_seeds=min_seeds):
        v_tr = (
            HOLDS
            if (tr.lo > -SPEED_TOL and tr.hi < SPEED_TOL)
            else FAILS
            if (tr.lo > SPEED_TOL or tr.hi < -SPEED_TOL)
            else UNSURE
        )
    else:
        v_tr = UNSURE
    v = combine([v_cv, v_tr])
    ours = (
        f"mean speed {u.text(1, 'rc/τ')}; CV of 10-rc segment speeds {cv.text(100, '%')}; "
        f"relative trend over the transit {tr.text(100, '%')}"
    )
    if v == HOLDS:
        why = f"segment-speed CV and trend are below {100 * SPEED_TOL:g} % with their 95 % CIs"
    elif v == FAILS:
        why = f"CV or trend exceeds {100 * SPEED_TOL:g} % with its CI"
    elif cv.n < min_seeds:
        ok = cv.mean < SPEED_TOL and abs(tr.mean) < SPEED_TOL
        why = (
            f"single seed: point values {'below' if ok else 'not below'} the "
            f"{100 * SPEED_TOL:g} % tolerance (no CI)"
        )
    else:
        why = f"a CI straddles the {100 * SPEED_TOL:g} % tolerance"
    return Claim(
        cid,
        label,
        paper,
        ours,
        v,
        why + " (tolerance is our choice)",
        "fig06_straight_snapshots",
        len(recs),
    )


def _claim_persistence(study: Study, min_seeds: int) -> Claim:
    wmap, note = _width_map(study)
    ws = [w for w in (wmap[8.0], wmap[12.0], wmap[16.0]) if w is not None]
    stats = {w: _stat(study.by_width(w), "persistence_length") for w in ws}
    ours = "; ".join(f"{_wl(w)}: {s.text(1, 'rc')}" for w, s in stats.items())
    label = "Strain persists over a longer length for wider constrictions"
    paper = (
        "“The strain persists over a longer length of the channels with wider "
        "constrictions.” (Conclusion; §3.4: shorter length for W = 8)"
    )
    if len(ws) < 2:
        return Claim(
            "strain_persistence",
            label,
            paper,
            ours or "no data",
            UNSURE,
            "need at least two widths" + note,
            "fig11_avg_positive_strain",
            _nmin(study, wmap),
        )
    vs = [greater(stats[b], stats[a], min_seeds) for a, b in zip(ws[:-1], ws[1:], strict=True)]
    v = combine(vs)
    pts = [
        f"{_wl(b)} > {_wl(a)}: " + ("agrees" if stats[b].mean > stats[a].mean else "disagrees")
        for a, b in zip(ws[:-1], ws[1:], strict=True)
    ]
    if v == HOLDS:
        why = "the FWHM of the ε̄₊ bump grows with the width (non-overlapping CIs)"
    elif v == FAILS:
        why = "a wider constriction has a significantly shorter FWHM"
    else:
        why = (
            "not separated at 95 % (or single seed); point values "
            f"({'; '.join(pts)} with the paper)"
        )
    return Claim(
        "strain_persistence",
        label,
        paper,
        ours + " (FWHM of ε̄₊(x) above the inlet baseline)",
        v,
        why + note,
        "fig11_avg_positive_strain",
        _nmin(study, wmap),
    )


def _claim_reynolds(study: Study) -> Claim:
    recs = study.complete("constriction")
    by_w = {}
    for r in recs:
        re_ = r.scalars.get("Re")
        if re_ is not None and math.isfinite(re_):
            by_w.setdefault(r.width, []).append(float(re_))
    vals = [x for v in by_w.values() for x in v]
    label = "Reynolds number between 0.1 and 1"
    paper = "“The Re numbers for these simulations are estimated to be in the range of 0.1 to 1.0.”"
    if not vals:
        return Claim(
            "reynolds",
            label,
            paper,
            "no flow field",
            UNSURE,
            "no developed-flow field to estimate Re from",
            "fig04_flow",
            0,
        )
    ours = (
        "; ".join(
            f"{_wl(w)}: Re = {min(v):.3g}" + (f"–{max(v):.3g}" if max(v) > min(v) else "")
            for w, v in sorted(by_w.items())
        )
        + " (Re = ρ̄ Q / η_app, lubrication η_app)"
    )
    inside = [0.1 <= x <= 1.0 for x in vals]
    v = HOLDS if all(inside) else FAILS if not any(inside) else UNSURE
    why = {
        HOLDS: "every run's flux-based Re lies in 0.1–1",
        FAILS: "every run's flux-based Re lies outside 0.1–1 (physics.md §8.3 expected 1–5 "
        "for these parameters)",
        UNSURE: "some runs inside, some outside 0.1–1",
    }[v]
    why += "; one developed flow per channel, no seed CI; η_app is an apparent (shear-thinning) "
    why += "viscosity"
    return Claim("reynolds", label, paper, ours, v, why, "fig04_flow", len(vals))


def build_claims(study: Study, min_seeds: int = 2) -> list[Claim]:
    """All claim rows, in a fixed order (see the module docstring for the verdict rules)."""
    rows = [_claim_sign(study, min_seeds)]

    def rho_extra(w: float) -> str:
        s = _stat(study.by_width(w), "rho_integral")
        return f"∫ρ_p dt {_wl(w)} {s.text(1, 'pores/mm²·τ')}"

    def max_extra(w: float) -> str:
        s = _stat(study.by_width(w), "max_strain_entry")
        return f"at entry {_wl(w)} {s.text(100, '%')}"

    rows.append(
        _claim_mid_largest(
            study,
            min_seeds,
            "max_strain_W12",
            "max_strain_peak",
            "Maximum positive strain largest for W = 12 (peak over the transit)",
            "“The maximum positive strain in the capsule occurs in the W = 12rc channel.” "
            "(Figs. 9, 14)",
            "fig14_max_strain",
            100.0,
            "%",
            extra=max_extra,
        )
    )
    rows.append(
        _claim_mid_largest(
            study,
            min_seeds,
            "mean_positive_strain_W12",
            "eps_pos_peak",
            "Average positive strain ε̄₊ largest for W = 12 (peak over the transit)",
            "“The capsule in the W = 8rc channel has a lower average positive strain than the "
            "W = 12rc channel … the W = 12rc channel shows a higher averaged positive strain than "
            "W = 16rc” (Fig. 11)",
            "fig11_avg_positive_strain",
            100.0,
            "%",
        )
    )
    rows.append(
        _claim_mid_largest(
            study,
            min_seeds,
            "pore_density_W12",
            "rho_peak",
            "Pore density ρ_p largest for W = 12 (peak over the transit)",
            "“The W = 12rc channel has significantly higher ρp … W = 8rc and W = 16rc show "
            "lower ρp” (Fig. 13)",
            "fig13_pore_density",
            1.0,
            "pores/mm²",
            extra=rho_extra,
        )
    )
    rows.append(
        _claim_exit_shape(
            study,
            min_seeds,
            8.0,
            {"parachute"},
            "“The capsule in the W = 8rc channel forms a parachute shape "
            "from an ellipsoidal shape as it exits the constriction.”",
        )
    )
    rows.append(
        _claim_exit_shape(
            study,
            min_seeds,
            12.0,
            {"mushroom"},
            "“The capsule squeezed through, W = 12rc channel … forms a mushroom shape.”",
        )
    )
    rows.append(
        _claim_exit_shape(
            study,
            min_seeds,
            16.0,
            {"bullet"},
            "“The capsule squeezing through the W = 16rc channel deforms "
            "the least amongst the three and exits with a bullet shape.”",
        )
    )
    rows.append(_claim_speed(study, min_seeds))
    rows.append(
        _claim_straight_shape(
            study,
            min_seeds,
            0.04,
            {"circular"},
            "“At low flow rates the capsule appears to be circular” (Fig. 5a, f = 0.04)",
        )
    )
    rows.append(
        _claim_straight_shape(
            study,
            min_seeds,
            0.08,
            {"egg"},
            "“and then deforms to form an egg shape” (Fig. 5b, f = 0.08)",
        )
    )
    rows.append(
        _claim_straight_shape(
            study,
            min_seeds,
            0.2,
            {"triangular"},
            "“As the flow rate is increased further the capsule forms a "
            "triangle shape” (Fig. 5c, f = 0.2)",
        )
    )
    rows.append(
        _claim_straight_shape(
            study,
            min_seeds,
            0.5,
            {"bullet", "arrowhead"},
            "“and then an arrowhead or a bullet shape” (Fig. 5d, f = 0.5)",
        )
    )
    rows.append(
        _claim_straight_shape(
            study,
            min_seeds,
            0.06,
            {"egg"},
            "“As the capsule is transported in a channel of uniform "
            "width it assumes a classic egg shape” (Fig. 6, f = 0.06)",
            cid="straight_steady_egg_f0.06",
        )
    )
    rows.append(_claim_constant_speed(study, min_seeds))
    rows.append(_claim_persistence(study, min_seeds))
    rows.append(_claim_reynolds(study))
    return rows


def claims_frame(claims: Sequence[Claim]) -> pd.DataFrame:
    return pd.DataFrame([c.as_dict() for c in claims])
