//! The simulation box: periodic in x, periodic in y or bounded by walls.

use crate::model::Model;

/// Box lengths and periodicity, with the minimum-image and wrapping rules.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Domain {
    pub lx: f64,
    pub ly: f64,
    pub periodic_y: bool,
}

impl Domain {
    /// The box of a model.
    pub fn of(model: &Model) -> Domain {
        Domain {
            lx: model.lx,
            ly: model.ly,
            periodic_y: model.periodic_y,
        }
    }

    /// The minimum image of a separation along x.
    #[inline(always)]
    pub fn image_x(&self, dx: f64) -> f64 {
        dx - self.lx * (dx / self.lx).round()
    }

    /// The minimum image of a separation along y (unchanged between walls).
    #[inline(always)]
    pub fn image_y(&self, dy: f64) -> f64 {
        if self.periodic_y {
            dy - self.ly * (dy / self.ly).round()
        } else {
            dy
        }
    }

    /// A position wrapped into [0, lx) (and [0, ly) when periodic in y).
    #[inline(always)]
    pub fn wrap(&self, x: f64, y: f64) -> (f64, f64) {
        let mut x = x - self.lx * (x / self.lx).floor();
        if x >= self.lx {
            x = 0.0;
        }
        let y = if self.periodic_y {
            let y = y - self.ly * (y / self.ly).floor();
            if y >= self.ly {
                0.0
            } else {
                y
            }
        } else {
            y
        };
        (x, y)
    }

    /// The drift's wrap of a position that moved less than one box length: shifted back by one
    /// box length along x, and along y when periodic. Conditional shifts rather than `wrap`'s
    /// floor, so a position inside the box keeps its bits. The result can be exactly `lx` (or
    /// `ly`) by the round-off of x + lx; the drift maps x = lx to 0 with [`Domain::seam_x`]
    /// after its fluid-region test.
    #[inline(always)]
    pub fn shift_back(&self, x: f64, y: f64) -> (f64, f64) {
        let mut x = x;
        if x >= self.lx {
            x -= self.lx;
        } else if x < 0.0 {
            x += self.lx;
        }
        let mut y = y;
        if self.periodic_y {
            if y >= self.ly {
                y -= self.ly;
            } else if y < 0.0 {
                y += self.ly;
            }
        }
        (x, y)
    }

    /// x, or 0 where the round-off of a wrap gave x = lx (the guard of the periodic seam).
    #[inline(always)]
    pub fn seam_x(&self, x: f64) -> f64 {
        if x >= self.lx {
            0.0
        } else {
            x
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn images_and_wrapping() {
        let d = Domain {
            lx: 10.0,
            ly: 4.0,
            periodic_y: true,
        };
        assert_eq!(d.image_x(9.0), -1.0);
        assert_eq!(d.image_x(-6.0), 4.0);
        assert_eq!(d.image_y(3.0), -1.0);
        assert_eq!(d.wrap(-0.5, 4.5), (9.5, 0.5));
        assert_eq!(d.wrap(10.0, -1e-20).0, 0.0);
        let (_, y) = d.wrap(0.0, -1e-20);
        assert!((0.0..4.0).contains(&y));
        let walls = Domain {
            periodic_y: false,
            ..d
        };
        assert_eq!(walls.image_y(3.0), 3.0);
        assert_eq!(walls.wrap(1.0, 5.0), (1.0, 5.0));
        // the drift's wrap: one shift back, the seam guard apart
        assert_eq!(d.shift_back(-0.5, 4.5), (9.5, 0.5));
        assert_eq!(d.shift_back(10.25, -1.0), (0.25, 3.0));
        assert_eq!(d.shift_back(3.0, 2.0), (3.0, 2.0));
        let (x, _) = d.shift_back(-1e-20, 1.0);
        assert_eq!((x, d.seam_x(x)), (10.0, 0.0));
        assert_eq!(walls.shift_back(-0.5, 4.5), (9.5, 4.5));
    }
}
