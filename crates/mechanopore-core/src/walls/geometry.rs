//! Wall geometry: polylines of line segments, the nearest point on each polyline, which side is
//! fluid, and a per-cell list of the segments that can matter.
//!
//! Nearest point (physics.md §4.2): vector projection t = clamp((P−A)·(B−A)/|B−A|², 0, 1),
//! W = A + t(B−A); this replaces the paper's slope formulas (its eq. 13 has a sign error) and
//! handles vertical segments. One imaginary particle per polyline per particle, at the polyline's
//! globally nearest point (decision 9 of physics.md §7). The sign of the distance uses the segment
//! normal at interior feet and the pseudo-normal n_in + n_out at vertices, which is correct at
//! both convex and re-entrant corners.

use crate::model::{FluidSide, Model, PolylineModel};

/// A wall segment with its fluid-side unit normal and the pseudo-normals of its end points.
#[derive(Debug, Clone, Copy)]
pub struct Segment {
    pub ax: f64,
    pub ay: f64,
    pub ex: f64,
    pub ey: f64,
    pub inv_len2: f64,
    pub nx: f64,
    pub ny: f64,
    pub pn_a: [f64; 2],
    pub pn_b: [f64; 2],
    pub polyline: u32,
}

/// The nearest point of one polyline to a particle, in the particle's periodic frame.
#[derive(Debug, Clone, Copy)]
pub struct Nearest {
    pub polyline: u32,
    pub wx: f64,
    pub wy: f64,
    /// Distance, positive on the fluid side, negative inside the wall.
    pub signed: f64,
}

/// [`Walls::quiet`]'s bit of a cell that is fluid throughout.
pub(crate) const CALM: i32 = 1;
/// [`Walls::quiet`]'s bit of a calm cell that no wall segment comes within the wall cutoff of.
pub(crate) const FAR: i32 = 2;
/// The quiet grid's cells are the candidate grid's split this many times along each axis:
/// the finer they are, the nearer to a wall the flags reach (a cell is calm when no boundary
/// comes within its half diagonal, far when none comes within the cutoff plus it).
pub(crate) const QUIET_SPLIT: usize = 3;
/// Quiet cells a word of [`Walls::quiet`] holds (two bits each).
pub(crate) const QUIET_PER_WORD: usize = 16;

/// A candidate segment for one cell: the segment and the x shift of its periodic image.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    segment: u32,
    shift_x: f64,
}

/// All walls of a system, with per-cell candidate segments.
#[derive(Debug, Clone)]
pub struct Walls {
    pub segments: Vec<Segment>,
    pub n_polylines: usize,
    cand_start: Vec<u32>,
    cands: Vec<Candidate>,
    /// True for a cell with no wall within reach whose centre is inside a wall.
    solid: Vec<bool>,
    ncx: usize,
    ncy: usize,
    csx: f64,
    csy: f64,
    /// Per cell of the quiet grid, the bits [`CALM`] and [`FAR`], sixteen cells a word
    /// (`Walls::quiet`).
    quiet: Vec<i32>,
    /// The quiet grid: cell width, height, count along x and y.
    qcsx: f64,
    qcsy: f64,
    qncx: usize,
    qncy: usize,
}

fn unit_left_normal(dx: f64, dy: f64, side: FluidSide) -> [f64; 2] {
    let l = (dx * dx + dy * dy).sqrt();
    let (nx, ny) = (-dy / l, dx / l);
    match side {
        FluidSide::Left => [nx, ny],
        FluidSide::Right => [-nx, -ny],
    }
}

fn build_segments(polylines: &[PolylineModel]) -> Vec<Segment> {
    let mut segs = Vec::new();
    for (pi, pl) in polylines.iter().enumerate() {
        let mut pts = pl.points.clone();
        if pl.closed && pts.first() != pts.last() {
            pts.push(pts[0]);
        }
        let n = pts.len() - 1;
        let normals: Vec<[f64; 2]> = (0..n)
            .map(|k| {
                unit_left_normal(
                    pts[k + 1][0] - pts[k][0],
                    pts[k + 1][1] - pts[k][1],
                    pl.fluid_side,
                )
            })
            .collect();
        for k in 0..n {
            let (a, b) = (pts[k], pts[k + 1]);
            let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
            let nk = normals[k];
            let prev = if k > 0 {
                Some(normals[k - 1])
            } else if pl.closed {
                Some(normals[n - 1])
            } else {
                None
            };
            let next = if k + 1 < n {
                Some(normals[k + 1])
            } else if pl.closed {
                Some(normals[0])
            } else {
                None
            };
            let pn_a = prev.map_or(nk, |p| [p[0] + nk[0], p[1] + nk[1]]);
            let pn_b = next.map_or(nk, |q| [q[0] + nk[0], q[1] + nk[1]]);
            segs.push(Segment {
                ax: a[0],
                ay: a[1],
                ex,
                ey,
                inv_len2: 1.0 / (ex * ex + ey * ey),
                nx: nk[0],
                ny: nk[1],
                pn_a,
                pn_b,
                polyline: pi as u32,
            });
        }
    }
    segs
}

/// Foot of the perpendicular from (px, py) on segment `s` shifted by `shift_x`: (wx, wy, t, d²).
#[inline(always)]
fn foot(s: &Segment, shift_x: f64, px: f64, py: f64) -> (f64, f64, f64, f64) {
    let ax = s.ax + shift_x;
    let t = (((px - ax) * s.ex + (py - s.ay) * s.ey) * s.inv_len2).clamp(0.0, 1.0);
    let wx = ax + t * s.ex;
    let wy = s.ay + t * s.ey;
    let d2 = (px - wx) * (px - wx) + (py - wy) * (py - wy);
    (wx, wy, t, d2)
}

#[inline(always)]
fn side_sign(s: &Segment, t: f64, px: f64, py: f64, wx: f64, wy: f64) -> f64 {
    let n = if t <= 0.0 {
        s.pn_a
    } else if t >= 1.0 {
        s.pn_b
    } else {
        [s.nx, s.ny]
    };
    if (px - wx) * n[0] + (py - wy) * n[1] < 0.0 {
        -1.0
    } else {
        1.0
    }
}

impl Walls {
    /// Builds the walls and the candidate lists of a grid of `ncx` × `ncy` cells over the box
    /// (a segment is a candidate of a cell when it comes within `reach` of the cell), and the
    /// flags of the quiet grid (`Walls::quiet`; `cutoff`: the wall force's range, at most
    /// `reach`).
    pub fn new(
        polylines: &[PolylineModel],
        lx: f64,
        ly: f64,
        ncx: usize,
        ncy: usize,
        reach: f64,
        cutoff: f64,
    ) -> Walls {
        let segments = build_segments(polylines);
        let (csx, csy) = (lx / ncx as f64, ly / ncy as f64);
        let half_diag = 0.5 * (csx * csx + csy * csy).sqrt();
        let mut cand_start = Vec::with_capacity(ncx * ncy + 1);
        let mut cands = Vec::new();
        let mut solid = Vec::with_capacity(ncx * ncy);
        cand_start.push(0);
        for cx in 0..ncx {
            for cy in 0..ncy {
                let (px, py) = ((cx as f64 + 0.5) * csx, (cy as f64 + 0.5) * csy);
                let before = cands.len();
                for (k, s) in segments.iter().enumerate() {
                    for shift_x in [0.0, -lx, lx] {
                        let (_, _, _, d2) = foot(s, shift_x, px, py);
                        if d2.sqrt() <= reach + half_diag {
                            cands.push(Candidate {
                                segment: k as u32,
                                shift_x,
                            });
                        }
                    }
                }
                // Group by polyline so the per-polyline minimum is one pass.
                cands[before..].sort_by_key(|c| segments[c.segment as usize].polyline);
                cand_start.push(cands.len() as u32);
                let inside = if cands.len() == before && !segments.is_empty() {
                    let w = Walls::nearest_brute(&segments, polylines.len(), lx, px, py);
                    w.iter().any(|n| n.signed < 0.0)
                } else {
                    false
                };
                solid.push(inside);
            }
        }
        let (qncx, qncy) = (ncx * QUIET_SPLIT, ncy * QUIET_SPLIT);
        let (qcsx, qcsy) = (lx / qncx as f64, ly / qncy as f64);
        // without walls there is nothing to flag (and a large periodic box would pay memory)
        let quiet = if segments.is_empty() {
            Vec::new()
        } else {
            Walls::quiet_flags(
                &segments,
                polylines.len(),
                lx,
                (qcsx, qcsy),
                qncx,
                qncy,
                cutoff,
            )
        };
        Walls {
            segments,
            n_polylines: polylines.len(),
            cand_start,
            cands,
            solid,
            ncx,
            ncy,
            csx,
            csy,
            quiet,
            qcsx,
            qcsy,
            qncx,
            qncy,
        }
    }

    /// The [`CALM`] and [`FAR`] bits of each cell of a grid of `ncx` × `ncy` cells of `cs`,
    /// from its centre: calm when no boundary comes within the half diagonal and the centre is
    /// on the fluid side of every polyline, far when calm and no boundary comes within
    /// `cutoff` plus the half diagonal (each with room for the rounding of the distances).
    fn quiet_flags(
        segments: &[Segment],
        npl: usize,
        lx: f64,
        cs: (f64, f64),
        ncx: usize,
        ncy: usize,
        cutoff: f64,
    ) -> Vec<i32> {
        let half_diag = 0.5 * (cs.0 * cs.0 + cs.1 * cs.1).sqrt();
        let room = |d: f64| d * (1.0 + 1e-9) + 1e-9;
        let (clear, far) = (room(half_diag), room(cutoff + half_diag));
        let mut quiet = vec![0i32; (ncx * ncy).div_ceil(QUIET_PER_WORD)];
        for cx in 0..ncx {
            for cy in 0..ncy {
                let (px, py) = ((cx as f64 + 0.5) * cs.0, (cy as f64 + 0.5) * cs.1);
                // each polyline's nearest point; the nearest of them is the nearest boundary
                let near = Walls::nearest_brute(segments, npl, lx, px, py);
                let nearest = near
                    .iter()
                    .map(|n| n.signed.abs())
                    .fold(f64::INFINITY, f64::min);
                let calm = nearest > clear && near.iter().all(|n| n.signed > 0.0);
                let bits = (calm as i32 * CALM) | ((calm && nearest > far) as i32 * FAR);
                let c = cx * ncy + cy;
                quiet[c / QUIET_PER_WORD] |= bits << (2 * (c % QUIET_PER_WORD));
            }
        }
        quiet
    }

    /// The walls of `model` on its list's grid of `ncx` × `ncy` cells: candidates within the
    /// wall cutoff plus half the grid cutoff (the crossing rule's reach), the quiet flags for
    /// the wall cutoff. What the engine builds.
    pub(crate) fn of_model(model: &Model, ncx: usize, ncy: usize) -> Walls {
        Walls::new(
            &model.polylines,
            model.lx,
            model.ly,
            ncx,
            ncy,
            model.wall.r_cut + 0.5 * model.grid_cutoff(),
            model.wall.r_cut,
        )
    }

    fn nearest_brute(segments: &[Segment], npl: usize, lx: f64, px: f64, py: f64) -> Vec<Nearest> {
        let mut best: Vec<Option<(f64, Nearest)>> = vec![None; npl];
        for s in segments {
            for shift_x in [0.0, -lx, lx] {
                let (wx, wy, t, d2) = foot(s, shift_x, px, py);
                let slot = &mut best[s.polyline as usize];
                if slot.is_none_or(|(b, _)| d2 < b) {
                    let signed = side_sign(s, t, px, py, wx, wy) * d2.sqrt();
                    *slot = Some((
                        d2,
                        Nearest {
                            polyline: s.polyline,
                            wx,
                            wy,
                            signed,
                        },
                    ));
                }
            }
        }
        best.into_iter().flatten().map(|(_, n)| n).collect()
    }

    /// The cell of a point of the box (clamped into the grid).
    #[inline(always)]
    pub fn cell_of(&self, x: f64, y: f64) -> usize {
        let cx = ((x / self.csx) as isize).clamp(0, self.ncx as isize - 1) as usize;
        let cy = ((y / self.csy) as isize).clamp(0, self.ncy as isize - 1) as usize;
        cx * self.ncy + cy
    }

    /// Per cell of the quiet grid (`Walls::quiet_grid`), the bit [`CALM`] where the whole cell
    /// is fluid (no wall boundary within its half diagonal of the centre, the centre on the
    /// fluid side of every polyline: a particle that lands there crossed no wall,
    /// `Walls::cross_in` finds it on the fluid side of every polyline it visits), and the bit
    /// [`FAR`] where it is calm and no boundary comes within the wall cutoff of any of its
    /// points (a particle there feels no wall). Two bits a cell, sixteen cells a word (cell c in
    /// bits 2 (c mod 16) and up of word c / 16), so that the table of a paper channel's 48 000
    /// cells (12 KB) stays in the L1 cache: the drift's vector path reads it with a gather of
    /// words, hence `i32`. [`Walls::quiet_bits`] unpacks one cell.
    #[inline(always)]
    pub fn quiet(&self) -> &[i32] {
        &self.quiet
    }

    /// The [`CALM`] and [`FAR`] bits of quiet cell `c`.
    #[inline(always)]
    pub fn quiet_bits(&self, c: usize) -> i32 {
        (self.quiet[c / QUIET_PER_WORD] >> (2 * (c % QUIET_PER_WORD))) & (CALM | FAR)
    }

    /// The quiet grid: (cell width, cell height, cells along x, cells along y); a point's cell
    /// is `clamp(trunc(x / width), 0, ncx − 1) · ncy + clamp(trunc(y / height), 0, ncy − 1)`.
    #[inline(always)]
    pub fn quiet_grid(&self) -> (f64, f64, usize, usize) {
        (self.qcsx, self.qcsy, self.qncx, self.qncy)
    }

    /// Whether the point lies in a far cell of the quiet grid: its wall force is the body
    /// force alone.
    #[inline(always)]
    pub fn is_far(&self, x: f64, y: f64) -> bool {
        let cx = ((x / self.qcsx) as isize).clamp(0, self.qncx as isize - 1) as usize;
        let cy = ((y / self.qcsy) as isize).clamp(0, self.qncy as isize - 1) as usize;
        self.quiet_bits(cx * self.qncy + cy) & FAR != 0
    }

    /// Whether the cell has no wall within reach and lies inside a wall.
    #[inline(always)]
    pub fn is_solid(&self, cell: usize) -> bool {
        self.solid[cell]
    }

    /// Whether the cell has any candidate segment.
    #[inline(always)]
    pub fn has_candidates(&self, cell: usize) -> bool {
        self.cand_start[cell] != self.cand_start[cell + 1]
    }

    /// Calls `f` with the nearest point of every polyline that has a segment within reach of the
    /// point's cell (the globally nearest point of that polyline whenever it is within reach).
    #[inline(always)]
    pub fn for_each_nearest(&self, px: f64, py: f64, f: impl FnMut(Nearest)) {
        self.for_each_nearest_in(self.cell_of(px, py), px, py, f);
    }

    /// [`Walls::for_each_nearest`] with the point's cell given (`cell` = `cell_of(px, py)`).
    #[inline(always)]
    pub fn for_each_nearest_in(&self, cell: usize, px: f64, py: f64, mut f: impl FnMut(Nearest)) {
        let (lo, hi) = (
            self.cand_start[cell] as usize,
            self.cand_start[cell + 1] as usize,
        );
        let mut k = lo;
        while k < hi {
            let pl = self.segments[self.cands[k].segment as usize].polyline;
            let mut best_d2 = f64::INFINITY;
            let mut best = (0.0, 0.0, 0.0, 0usize);
            while k < hi {
                let c = self.cands[k];
                let s = &self.segments[c.segment as usize];
                if s.polyline != pl {
                    break;
                }
                let (wx, wy, t, d2) = foot(s, c.shift_x, px, py);
                if d2 < best_d2 {
                    best_d2 = d2;
                    best = (wx, wy, t, c.segment as usize);
                }
                k += 1;
            }
            let (wx, wy, t, si) = best;
            let signed = side_sign(&self.segments[si], t, px, py, wx, wy) * best_d2.sqrt();
            f(Nearest {
                polyline: pl,
                wx,
                wy,
                signed,
            });
        }
    }

    /// Whether the point lies on the solid side of the nearest point of some polyline within
    /// reach of its cell.
    #[inline(always)]
    pub fn penetrates(&self, px: f64, py: f64) -> bool {
        let mut inside = false;
        self.for_each_nearest(px, py, |near| inside |= near.signed < 0.0);
        inside
    }

    /// Whether the point lies inside a wall: in a solid cell, or on the solid side of a
    /// polyline within reach.
    #[inline(always)]
    pub fn contains(&self, px: f64, py: f64) -> bool {
        self.is_solid(self.cell_of(px, py)) || self.penetrates(px, py)
    }

    /// Signed distance of a point to every polyline (exhaustive; for tests and setup).
    pub fn signed_distances(&self, lx: f64, px: f64, py: f64) -> Vec<f64> {
        Walls::nearest_brute(&self.segments, self.n_polylines, lx, px, py)
            .iter()
            .map(|n| n.signed)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn channel() -> Vec<PolylineModel> {
        crate::testing::paper_constriction()
    }

    /// Every point of a calm cell is fluid: in the paper's constriction (its ramps, ridges
    /// and the solid under them; candidate cells of 1 × 1 and of 1.25 × 0.8, the engine's reach
    /// 1.5, quiet cells a third as wide and high), 16 random points and the 4 corners of each calm
    /// cell are on the fluid side of every polyline (brute force) and `penetrates` (the
    /// crossing rule's test) finds none inside; those of a far cell are also beyond the wall
    /// cutoff of every polyline. Every far cell is calm, and there are calm cells that are not
    /// far (the band beside the walls that the drift's vector path takes over from the scalar
    /// code).
    #[test]
    fn calm_cells_are_fluid_throughout() {
        let mut rnd = crate::testing::uniform(99);
        for (ncx, ncy) in [(300, 40), (240, 50)] {
            let w = Walls::new(&channel(), 300.0, 40.0, ncx, ncy, 1.5, 1.0);
            let (csx, csy, qncx, qncy) = w.quiet_grid();
            assert_eq!((qncx, qncy), (QUIET_SPLIT * ncx, QUIET_SPLIT * ncy));
            let (mut calm, mut far_only_calm) = (0, 0);
            for c in 0..qncx * qncy {
                let q = w.quiet_bits(c);
                if q & FAR != 0 {
                    assert!(q & CALM != 0, "cell {c} is far but not calm");
                }
                if q & CALM == 0 {
                    continue;
                }
                calm += 1;
                far_only_calm += (q & FAR == 0) as usize;
                let (x0, y0) = ((c / qncy) as f64 * csx, (c % qncy) as f64 * csy);
                let corners = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)];
                let random = (0..16).map(|_| (rnd(), rnd()));
                for (u, v) in corners.into_iter().chain(random) {
                    let (x, y) = (x0 + u * csx, y0 + v * csy);
                    let d = w.signed_distances(300.0, x, y);
                    assert!(
                        d.iter().all(|&d| d > 0.0),
                        "({x}, {y}) in calm cell {c}: {d:?}"
                    );
                    assert!(!w.penetrates(x, y), "({x}, {y}) in calm cell {c}");
                    if q & FAR != 0 {
                        assert!(d.iter().all(|&d| d > 1.0), "({x}, {y}) in far cell {c}");
                    }
                }
            }
            assert!(
                far_only_calm > 2 * qncx,
                "{far_only_calm} of {calm} calm cells not far"
            );
        }
    }

    #[test]
    fn signs_and_distances_in_constriction() {
        let w = Walls::new(&channel(), 300.0, 40.0, 300, 40, 1.0, 1.0);
        // middle of the constriction: 6 from each wall
        let d = w.signed_distances(300.0, 150.0, 20.0);
        assert!((d[0] - 6.0).abs() < 1e-12 && (d[1] - 6.0).abs() < 1e-12);
        // below the ridge: inside the bottom wall
        let d = w.signed_distances(300.0, 150.0, 13.0);
        assert!((d[0] + 1.0).abs() < 1e-12);
        // valley kink at x = 70, a point just above the corner
        let d = w.signed_distances(300.0, 70.0, 0.5);
        assert!(d[0] > 0.0);
        let d = w.signed_distances(300.0, 70.0, -0.2);
        assert!(d[0] < 0.0);
        // ridge kink at x = 140: a point up-left of the vertex is fluid, one below-right is solid
        let d = w.signed_distances(300.0, 139.0, 15.0);
        assert!(d[0] > 0.0);
        let d = w.signed_distances(300.0, 141.0, 13.5);
        assert!(d[0] < 0.0);
    }

    #[test]
    fn candidates_agree_with_brute_force() {
        let w = Walls::new(&channel(), 300.0, 40.0, 300, 40, 1.0, 1.0);
        let mut rnd = crate::testing::uniform(12345);
        for _ in 0..20000 {
            let (x, y) = (rnd() * 300.0, rnd() * 40.0);
            let brute = w.signed_distances(300.0, x, y);
            w.for_each_nearest(x, y, |n| {
                if n.signed.abs() <= 1.0 {
                    assert!((n.signed - brute[n.polyline as usize]).abs() < 1e-12);
                }
            });
        }
    }

    #[test]
    fn periodic_image_is_used() {
        // a slanted wall crossing x = 0: a particle at x = 299.5 sees the image near x = 0
        let pl = vec![PolylineModel {
            points: vec![[0.0, 1.0], [10.0, 0.0], [290.0, 0.0], [300.0, 1.0]],
            fluid_side: FluidSide::Left,
            closed: false,
            velocity: [0.0, 0.0],
        }];
        let w = Walls::new(&pl, 300.0, 40.0, 300, 40, 1.0, 1.0);
        let mut got = None;
        w.for_each_nearest(299.9, 1.5, |n| got = Some(n));
        let n = got.unwrap();
        assert!(n.signed > 0.0 && n.signed < 0.6);
    }
}
