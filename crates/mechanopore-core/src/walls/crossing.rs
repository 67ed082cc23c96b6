//! The wall-crossing rule (physics.md §4.5, decision 12). Soft walls can be crossed: after the
//! drift, a particle on the solid side of a polyline (the deepest one if several) is mirrored
//! through that polyline's nearest point, r ← 2W − r; then v → 2U − v in the frame of the wall
//! (v → −v for a wall at rest), ω → −ω, and the stored F and τ are negated so that the second
//! half-kick stays consistent. A particle still inside a wall after the mirror stops the run.

use super::Walls;

/// What the rule did with one drifted position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Crossing {
    /// The position is in the fluid (nothing changed).
    Fluid,
    /// Mirrored to this position, the particle's quantities reversed.
    Mirrored(f64, f64),
    /// Mirrored to this position, which is still inside a wall (the run stops).
    StillInside(f64, f64),
}

/// The quantities of one particle that a crossing reverses.
pub(crate) struct Reversed<'a> {
    pub vx: &'a mut f64,
    pub vy: &'a mut f64,
    pub spin: &'a mut f64,
    pub fx: &'a mut f64,
    pub fy: &'a mut f64,
    pub torque: &'a mut f64,
}

impl Walls {
    /// The crossing rule on the drifted position (x, y): `velocity` is each polyline's velocity.
    #[inline(always)]
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) fn cross(&self, velocity: &[[f64; 2]], x: f64, y: f64, p: Reversed) -> Crossing {
        self.cross_in(self.cell_of(x, y), velocity, x, y, p)
    }

    /// [`Walls::cross`] with the position's cell given (`cell` = `cell_of(x, y)`).
    #[inline(always)]
    pub(crate) fn cross_in(
        &self,
        cell: usize,
        velocity: &[[f64; 2]],
        x: f64,
        y: f64,
        p: Reversed,
    ) -> Crossing {
        let mut deepest: Option<(f64, f64, f64, u32)> = None;
        self.for_each_nearest_in(cell, x, y, |near| {
            if near.signed < 0.0 && deepest.is_none_or(|d| near.signed < d.0) {
                deepest = Some((near.signed, near.wx, near.wy, near.polyline));
            }
        });
        let Some((_, wx, wy, pl)) = deepest else {
            return Crossing::Fluid;
        };
        // mirror through the nearest wall point, bounce back (in the frame of a moving wall:
        // v → 2 u_wall − v)
        let nx = 2.0 * wx - x;
        let ny = 2.0 * wy - y;
        let u = velocity[pl as usize];
        if u == [0.0, 0.0] {
            *p.vx = -*p.vx;
            *p.vy = -*p.vy;
        } else {
            *p.vx = 2.0 * u[0] - *p.vx;
            *p.vy = 2.0 * u[1] - *p.vy;
        }
        *p.spin = -*p.spin;
        *p.fx = -*p.fx;
        *p.fy = -*p.fy;
        *p.torque = -*p.torque;
        if self.penetrates(nx, ny) {
            Crossing::StillInside(nx, ny)
        } else {
            Crossing::Mirrored(nx, ny)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{FluidSide, PolylineModel};

    /// A particle below a sliding floor: mirrored to the fluid side, v → 2U − v, ω, F, τ
    /// reversed; one in the fluid untouched.
    #[test]
    fn mirror_and_reverse() {
        let floor = PolylineModel {
            points: vec![[0.0, 0.0], [20.0, 0.0]],
            fluid_side: FluidSide::Left,
            closed: false,
            velocity: [0.5, 0.0],
        };
        let w = Walls::new(&[floor], 20.0, 10.0, 20, 10, 1.0, 1.0);
        fn rev(q: &mut [f64; 6]) -> Reversed<'_> {
            let [vx, vy, spin, fx, fy, torque] = q;
            Reversed {
                vx,
                vy,
                spin,
                fx,
                fy,
                torque,
            }
        }
        let mut q = [0.25, -1.0, 2.0, 3.0, -4.0, 5.0];
        assert_eq!(
            w.cross(&[[0.5, 0.0]], 4.0, 0.5, rev(&mut q)),
            Crossing::Fluid
        );
        assert_eq!(q, [0.25, -1.0, 2.0, 3.0, -4.0, 5.0]);
        assert_eq!(
            w.cross(&[[0.5, 0.0]], 4.0, -0.25, rev(&mut q)),
            Crossing::Mirrored(4.0, 0.25)
        );
        assert_eq!(q, [0.75, 1.0, -2.0, -3.0, 4.0, -5.0]);
    }
}
