"""Transit animation: the membrane coloured by bond strain moving through the drawn channel.

Frames are drawn by matplotlib's Agg canvas (no pyplot) at a fixed 1280 × 288 px (a multiple
of 16 both ways, so libx264 needs no rescaling) and written as H.264 MP4 through imageio +
imageio-ffmpeg (which ships its own ffmpeg binary).  If imageio or its ffmpeg is unavailable the
animation falls back to an animated GIF written by Pillow (installed with matplotlib).

Colour: the strain of each bond in bead-identity order, (l̄ − l0_q)/l0_q, with l̄ the mean over
the saved frames within ± ``smooth`` of the drawn one — instantaneous bond strains carry ≈ 3.5 %
thermal noise (physics.md §5.3), as large as the signal.  Symmetric colour scale ±vmax with vmax
the 99th percentile of |ε| over the drawn frames (clipped to 2–30 %).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from mechanopore.analysis.strain import area_centroid, bond_lengths
from mechanopore.analysis.transit import RC_UM, TransitRun, channel_height

__all__ = ["WIDTH_PX", "HEIGHT_PX", "animate_run", "ffmpeg_available"]

WIDTH_PX, HEIGHT_PX, DPI = 1280, 288, 100


def ffmpeg_available() -> bool:
    """True when imageio and an ffmpeg executable (imageio-ffmpeg's) can be used."""
    try:
        import imageio.v2  # noqa: F401
        import imageio_ffmpeg

        return bool(imageio_ffmpeg.get_ffmpeg_exe())
    except Exception:  # ImportError, or RuntimeError when the binary is missing
        return False


def _frames(run: TransitRun, max_frames: int) -> np.ndarray:
    f = run.n_frames
    if f == 0:
        return np.empty(0, dtype=int)
    return np.unique(np.linspace(0, f - 1, min(f, max(2, max_frames))).round().astype(int))


def _smoothed_strain(run: TransitRun, idx: np.ndarray, smooth: int) -> np.ndarray:
    lengths = bond_lengths(run.beads)  # (F, Nc) identity order
    csum = np.concatenate([np.zeros((1, lengths.shape[1])), np.cumsum(lengths, axis=0)])
    lo = np.clip(idx - smooth, 0, run.n_frames - 1)
    hi = np.clip(idx + smooth, 0, run.n_frames - 1) + 1
    mean = (csum[hi] - csum[lo]) / (hi - lo)[:, None]
    return mean / run.l0_q - 1.0


def animate_run(
    run: TransitRun,
    path: str | Path,
    *,
    max_frames: int = 160,
    fps: int = 20,
    smooth: int = 2,
    fmt: str | None = None,
) -> Path:
    """Writes the animation of ``run`` and returns its path.

    ``path`` is the file name without or with a ``.mp4``/``.gif`` suffix; the suffix is set to
    ``.mp4`` (ffmpeg available, or ``fmt="mp4"``) or ``.gif`` (fallback, or ``fmt="gif"``).
    ``max_frames`` evenly spaced saved frames are drawn.  Raises ValueError for a run without
    frames.
    """
    idx = _frames(run, max_frames)
    if idx.size == 0:
        raise ValueError(f"run {run.name} has no frames to animate")
    use_mp4 = (fmt or ("mp4" if ffmpeg_available() else "gif")) == "mp4"
    base = Path(path)
    if base.suffix in (".mp4", ".gif"):
        base = base.with_suffix("")
    # append (not replace) the suffix: run names such as "W4.8_s1" contain dots
    out = base.parent / (base.name + (".mp4" if use_mp4 else ".gif"))
    out.parent.mkdir(parents=True, exist_ok=True)

    eps = _smoothed_strain(run, idx, smooth)
    vmax = float(
        np.clip(np.nanpercentile(np.abs(eps), 99) if np.isfinite(eps).any() else 0.05, 0.02, 0.30)
    )
    from matplotlib import colormaps

    norm, cmap = Normalize(-100 * vmax, 100 * vmax), colormaps["RdBu_r"]
    fig = Figure(figsize=(WIDTH_PX / DPI, HEIGHT_PX / DPI), dpi=DPI)
    canvas = FigureCanvasAgg(fig)
    # axes box with equal aspect by construction (no adjustable shrinking between frames)
    aw = 0.86
    ah = min(0.62, aw * WIDTH_PX * (run.ly + 2.0) / max(run.lx, 1e-9) / HEIGHT_PX)
    ax = fig.add_axes((0.045, 0.17, aw, ah))
    cax = fig.add_axes((0.92, 0.17, 0.01, ah))
    xs = np.unique(np.concatenate([run.wall_bottom[:, 0], run.wall_top[:, 0], [0.0, run.lx]]))
    yb, yt = channel_height(run.wall_bottom, run.wall_top, xs)
    ax.fill_between(xs, -2, yb, color="0.82", lw=0)
    ax.fill_between(xs, yt, run.ly + 2, color="0.82", lw=0)
    ax.plot(xs, yb, color="0.35", lw=0.8)
    ax.plot(xs, yt, color="0.35", lw=0.8)
    for v in run.regions[1:5]:
        ax.axvline(v, color="0.6", ls="--", lw=0.6)
    ax.set_xlim(0, run.lx)
    ax.set_ylim(-1, run.ly + 1)
    ax.set_xlabel("x (rc)", fontsize=8)
    ax.set_ylabel("y (rc)", fontsize=8)
    ax.tick_params(labelsize=7)
    sec = ax.secondary_xaxis("top", functions=(lambda v: v * RC_UM, lambda v: v / RC_UM))
    sec.set_xlabel("x (µm)", fontsize=7)
    sec.tick_params(labelsize=6)
    lc = LineCollection([], cmap=cmap, norm=norm, linewidths=2.2, zorder=3)
    ax.add_collection(lc)
    (centre,) = ax.plot([], [], "k+", ms=5, zorder=4)
    cb = fig.colorbar(lc, cax=cax)
    cb.set_label("bond strain (%)", fontsize=7)
    cb.ax.tick_params(labelsize=6)
    w = run.width
    title = f"{run.name}: " + ("straight channel" if not math.isfinite(w) else f"W = {w:g} rc")
    # the title and the colour's legend are static; only the time and the centroid change
    # (text is most of a frame's drawing: 125 glyphs a frame were 60 % of the animations' time)
    head = fig.text(0.045, 0.95, title, fontsize=8, va="top")
    fig.text(
        0.045 + aw,
        0.95,
        f"colour: bond strain averaged over ±{smooth} saved frames",
        fontsize=8,
        va="top",
        ha="right",
    )
    canvas.draw()
    head_end = head.get_window_extent(canvas.get_renderer()).x1 / WIDTH_PX
    label = fig.text(head_end + 0.02, 0.95, "", fontsize=8, va="top")
    cen = area_centroid(run.beads[idx])
    # blitting: the static background (walls, axes, ticks, colour bar, titles) is rendered once
    for art in (lc, centre, label):
        art.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    images = []
    for j, i in enumerate(idx):
        b = run.beads[i].copy()
        shift = run.lx * math.floor(cen[j, 0] / run.lx) if run.lx > 0 else 0.0
        b[:, 0] -= shift
        lc.set_segments(np.stack([b, np.roll(b, -1, axis=0)], axis=1))
        lc.set_array(100 * eps[j])
        centre.set_data([cen[j, 0] - shift], [cen[j, 1]])
        cx = cen[j, 0]
        label.set_text(f"t = {run.time[i]:.1f} τ   centroid x = {cx:.1f} rc ({cx * RC_UM:.1f} µm)")
        canvas.restore_region(background)
        ax.draw_artist(lc)
        ax.draw_artist(centre)
        fig.draw_artist(label)
        images.append(np.asarray(canvas.buffer_rgba())[..., :3].copy())
    # written under a temporary name (its suffix, which ffmpeg and Pillow go by, kept) and
    # renamed when complete: an interrupted report leaves no half-written animation
    part = out.with_name(f".{out.stem}.part{out.suffix}")
    try:
        _write(images, part, use_mp4, fps)
        os.replace(part, out)
    finally:
        part.unlink(missing_ok=True)
    return out


def _write(images: list[np.ndarray], out: Path, use_mp4: bool, fps: int) -> None:
    """The frames ``images`` as an H.264 MP4 (``use_mp4``) or an animated GIF at ``out``."""
    if use_mp4:
        import imageio.v2 as imageio

        with imageio.get_writer(
            out,
            format="FFMPEG",
            mode="I",
            fps=fps,
            codec="libx264",
            quality=7,
            macro_block_size=16,
            pixelformat="yuv420p",
            ffmpeg_log_level="error",
        ) as writer:
            for im in images:
                writer.append_data(im)
    else:
        from PIL import Image

        frames = [Image.fromarray(im).convert("P", palette=Image.Palette.ADAPTIVE) for im in images]
        frames[0].save(
            out, save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0
        )
