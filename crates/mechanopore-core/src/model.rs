//! The serialised model: inert data describing a system, deserialised strictly
//! (`deny_unknown_fields`) from the plain dictionary the Python layer builds, and validated again
//! here. Field names are the contract with `mechanopore.config.RunConfig.engine_model`.

use serde::{Deserialize, Serialize};

use crate::error::{invalid_model, Result};
use crate::membranes::CapsuleModel;
use crate::rng::Noise;

/// Interaction parameters of one pair of particle kinds (physics.md §2.2, §2.7).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PairModel {
    pub kind_a: String,
    pub kind_b: String,
    /// Conservative amplitude a (force).
    pub a: f64,
    /// Central dissipation γ∥.
    pub gamma_par: f64,
    /// Transverse dissipation γ⊥ (0 with spin off: standard Groot–Warren DPD).
    pub gamma_perp: f64,
    /// Cutoff rc (length).
    pub r_cut: f64,
}

/// How the paper's γ⊥_fw = α Γ² γ⊥ combines with the Γ² of the dissipative force (physics.md §4.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LateralWeight {
    /// [C] default: the weight counted once, transverse friction α Γ² γ⊥.
    Single,
    /// Literal reading: α Γ⁴ γ⊥ (needs α ≳ 8 for no-slip; unstable).
    Double,
}

/// The arithmetic of the grid pair kernel (`pairs/`, physics.md §3.1).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PairPrecision {
    /// [C] default: every pair operation in f64 (the trajectories of `TRAJECTORY_VERSION`).
    #[default]
    Double,
    /// The pair kernel in f32 (dx, dy, dv, ω̄ rounded to f32 from their f64 differences), the
    /// per-pair results converted to f64 and summed in f64 (`pairs/mixed.rs`).
    Mixed,
}

impl PairPrecision {
    /// Both precisions, the default first.
    pub const ALL: [PairPrecision; 2] = [PairPrecision::Double, PairPrecision::Mixed];

    /// The name the model takes.
    pub fn name(self) -> &'static str {
        match self {
            PairPrecision::Double => "double",
            PairPrecision::Mixed => "mixed",
        }
    }
}

/// Deserialised by hand so that a bad value's error names the field.
impl<'de> Deserialize<'de> for PairPrecision {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        match s.as_str() {
            "double" => Ok(PairPrecision::Double),
            "mixed" => Ok(PairPrecision::Mixed),
            _ => Err(serde::de::Error::custom(format!(
                "pair_precision must be \"double\" or \"mixed\", got {s:?}"
            ))),
        }
    }
}

/// Imaginary-fluid-particle wall interaction (physics.md §4).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct WallModel {
    pub a: f64,
    pub gamma_par: f64,
    pub gamma_perp: f64,
    /// Slip modification parameter α.
    pub alpha: f64,
    pub r_cut: f64,
    pub lateral_weight: LateralWeight,
}

/// Which side of a polyline (relative to its direction of travel) holds the fluid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FluidSide {
    Left,
    Right,
}

/// One wall: a polyline of line segments.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PolylineModel {
    pub points: Vec<[f64; 2]>,
    pub fluid_side: FluidSide,
    pub closed: bool,
    /// The wall's velocity: it slides along itself (its shape does not move), and its imaginary
    /// particles move with it (simple shear between two walls). Zero: a wall at rest.
    #[serde(default)]
    pub velocity: [f64; 2],
}

/// The whole system.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Model {
    /// Box length along x (periodic).
    pub lx: f64,
    /// Box height along y (bounded by walls unless `periodic_y`).
    pub ly: f64,
    pub periodic_y: bool,
    pub kbt: f64,
    pub dt: f64,
    /// Modified velocity-Verlet predictor λ (physics.md §3).
    pub lambda: f64,
    pub mass: f64,
    pub inertia: f64,
    pub noise: Noise,
    /// The arithmetic of the grid pair kernel; absent: "double".
    #[serde(default)]
    pub pair_precision: PairPrecision,
    /// Integrate spins; false freezes ω = 0 (standard DPD when every γ⊥ = 0).
    pub spin: bool,
    pub seed: u32,
    /// Body force f^E on every particle (force units).
    pub body_force: [f64; 2],
    /// Names of the particle kinds; a particle's kind is an index into this list.
    pub kinds: Vec<String>,
    /// One entry per unordered pair of kinds.
    pub pairs: Vec<PairModel>,
    pub wall: WallModel,
    pub polylines: Vec<PolylineModel>,
    /// The longest interval between two rebuilds of the neighbour list (which sorts the
    /// particle arrays by cell): besides the displacement rule, the list is rebuilt at every
    /// step that is a multiple of `sort_every` (`neighbors/verlet.rs`).
    pub sort_every: u64,
    /// The Verlet skin of the neighbour list (length units): pairs within the grid cutoff +
    /// `skin` are listed, and the list is rebuilt when a particle has moved more than
    /// `skin / 2` since the last rebuild (measured from the middle of all the displacements,
    /// `neighbors/verlet.rs`). Only speed depends on it, not the forces.
    #[serde(default = "default_skin")]
    pub skin: f64,
    /// Capsules (ring + centre bead) and their elastic constants; none for a plain fluid.
    #[serde(default)]
    pub capsules: Vec<CapsuleModel>,
}

/// The default Verlet skin, 0.3 rc (about 8 list candidates per particle at ρ = 3).
pub const DEFAULT_SKIN: f64 = 0.3;

fn default_skin() -> f64 {
    DEFAULT_SKIN
}

fn finite_pos(field: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid_model(
            field,
            format!("must be a finite number > 0, got {v}"),
        ))
    }
}

fn finite_nonneg(field: &str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(invalid_model(
            field,
            format!("must be a finite number >= 0, got {v}"),
        ))
    }
}

impl Model {
    /// The paper's fluid (a = 50, γ∥ = γ⊥ = 45, kBT = 0.1, Δt = 0.005, λ = 0.5, m = 1,
    /// I = 0.125, rc = 1; wall a = 50, γ = 45, α = 1; uniform noise, double pair precision,
    /// spins on) in an lx × ly box with these walls, no body force, seed 0 and no capsule: the
    /// start the tests and benchmarks change what they need from (struct update syntax).
    pub fn paper_fluid(lx: f64, ly: f64, periodic_y: bool, polylines: Vec<PolylineModel>) -> Model {
        Model {
            lx,
            ly,
            periodic_y,
            kbt: 0.1,
            dt: 0.005,
            lambda: 0.5,
            mass: 1.0,
            inertia: 0.125,
            noise: Noise::Uniform,
            pair_precision: PairPrecision::Double,
            spin: true,
            seed: 0,
            body_force: [0.0, 0.0],
            kinds: vec!["fluid".into()],
            pairs: vec![PairModel {
                kind_a: "fluid".into(),
                kind_b: "fluid".into(),
                a: 50.0,
                gamma_par: 45.0,
                gamma_perp: 45.0,
                r_cut: 1.0,
            }],
            wall: WallModel {
                a: 50.0,
                gamma_par: 45.0,
                gamma_perp: 45.0,
                alpha: 1.0,
                r_cut: 1.0,
                lateral_weight: LateralWeight::Single,
            },
            polylines,
            sort_every: 50,
            skin: DEFAULT_SKIN,
            capsules: vec![],
        }
    }

    /// Parses the JSON form of the model (unknown keys are errors) and validates it.
    pub fn from_json(text: &str) -> Result<Model> {
        let model: Model =
            serde_json::from_str(text).map_err(|e| invalid_model("model", e.to_string()))?;
        model.validate()?;
        Ok(model)
    }

    /// Index of a kind name.
    pub fn kind_index(&self, name: &str) -> Option<usize> {
        self.kinds.iter().position(|k| k == name)
    }

    /// The cell edge of the neighbour grid: the largest cutoff of the wall and of every pair
    /// that involves the first kind (the solvent). Pairs of other kinds with a longer cutoff
    /// (capsule–capsule, rc = 1.5) are "long" pairs, searched among their few particles only.
    pub fn grid_cutoff(&self) -> f64 {
        let solvent = &self.kinds[0];
        self.pairs
            .iter()
            .filter(|p| &p.kind_a == solvent || &p.kind_b == solvent)
            .map(|p| p.r_cut)
            .fold(self.wall.r_cut, f64::max)
    }

    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<()> {
        finite_pos("lx", self.lx)?;
        finite_pos("ly", self.ly)?;
        finite_pos("kbt", self.kbt)?;
        finite_pos("dt", self.dt)?;
        finite_pos("mass", self.mass)?;
        finite_pos("inertia", self.inertia)?;
        if !(0.0..=1.0).contains(&self.lambda) {
            return Err(invalid_model(
                "lambda",
                format!("must be in [0, 1], got {}", self.lambda),
            ));
        }
        for (k, f) in self.body_force.iter().enumerate() {
            if !f.is_finite() {
                return Err(invalid_model(format!("body_force[{k}]"), "must be finite"));
            }
        }
        if self.sort_every == 0 {
            return Err(invalid_model("sort_every", "must be >= 1"));
        }
        finite_pos("skin", self.skin)?;
        if self.kinds.is_empty() {
            return Err(invalid_model(
                "kinds",
                "at least one particle kind is needed",
            ));
        }
        if self.kinds.len() > 255 {
            return Err(invalid_model("kinds", "at most 255 kinds"));
        }
        let nk = self.kinds.len();
        let mut seen = vec![false; nk * nk];
        for (i, p) in self.pairs.iter().enumerate() {
            let f = |name: &str| format!("pairs[{i}].{name}");
            let a = self.kind_index(&p.kind_a).ok_or_else(|| {
                invalid_model(f("kind_a"), format!("unknown kind '{}'", p.kind_a))
            })?;
            let b = self.kind_index(&p.kind_b).ok_or_else(|| {
                invalid_model(f("kind_b"), format!("unknown kind '{}'", p.kind_b))
            })?;
            if seen[a * nk + b] {
                return Err(invalid_model(
                    f("kind_b"),
                    format!("pair ({}, {}) is given twice", p.kind_a, p.kind_b),
                ));
            }
            seen[a * nk + b] = true;
            seen[b * nk + a] = true;
            finite_nonneg(&f("a"), p.a)?;
            finite_nonneg(&f("gamma_par"), p.gamma_par)?;
            finite_nonneg(&f("gamma_perp"), p.gamma_perp)?;
            finite_pos(&f("r_cut"), p.r_cut)?;
        }
        if let Some(missing) = seen.iter().position(|s| !s) {
            return Err(invalid_model(
                "pairs",
                format!(
                    "no parameters for the pair ({}, {})",
                    self.kinds[missing / nk],
                    self.kinds[missing % nk]
                ),
            ));
        }
        let w = &self.wall;
        finite_nonneg("wall.a", w.a)?;
        finite_nonneg("wall.gamma_par", w.gamma_par)?;
        finite_nonneg("wall.gamma_perp", w.gamma_perp)?;
        finite_nonneg("wall.alpha", w.alpha)?;
        finite_pos("wall.r_cut", w.r_cut)?;
        let cell = self.grid_cutoff();
        if self.lx < 3.0 * cell {
            return Err(invalid_model(
                "lx",
                format!("must be at least 3 cutoffs ({})", 3.0 * cell),
            ));
        }
        if self.periodic_y && self.ly < 3.0 * cell {
            return Err(invalid_model(
                "ly",
                format!("must be at least 3 cutoffs ({})", 3.0 * cell),
            ));
        }
        if self.periodic_y && !self.polylines.is_empty() {
            return Err(invalid_model(
                "polylines",
                "a box periodic in y has no walls; give no polylines or set periodic_y = false",
            ));
        }
        if !self.periodic_y && self.polylines.is_empty() {
            return Err(invalid_model(
                "polylines",
                "a box bounded in y needs walls (at least one polyline)",
            ));
        }
        for (i, pl) in self.polylines.iter().enumerate() {
            if pl.points.len() < 2 {
                return Err(invalid_model(
                    format!("polylines[{i}].points"),
                    "needs >= 2 points",
                ));
            }
            for (k, p) in pl.points.iter().enumerate() {
                if !(p[0].is_finite() && p[1].is_finite()) {
                    return Err(invalid_model(
                        format!("polylines[{i}].points[{k}]"),
                        "must be finite",
                    ));
                }
            }
            for k in 0..pl.points.len() - 1 {
                let (a, b) = (pl.points[k], pl.points[k + 1]);
                if a == b {
                    return Err(invalid_model(
                        format!("polylines[{i}].points[{}]", k + 1),
                        "repeats the previous point (zero-length segment)",
                    ));
                }
            }
            let v = pl.velocity;
            if !(v[0].is_finite() && v[1].is_finite()) {
                return Err(invalid_model(
                    format!("polylines[{i}].velocity"),
                    "must be finite",
                ));
            }
            let speed = (v[0] * v[0] + v[1] * v[1]).sqrt();
            if speed > 0.0 {
                let n = pl.points.len() + usize::from(pl.closed);
                for k in 0..n - 1 {
                    let (a, b) = (pl.points[k], pl.points[(k + 1) % pl.points.len()]);
                    let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
                    let len = (ex * ex + ey * ey).sqrt();
                    if (v[0] * ey - v[1] * ex).abs() > 1e-9 * speed * len {
                        return Err(invalid_model(
                            format!("polylines[{i}].velocity"),
                            "a moving wall must slide along itself (every segment parallel to \
                             its velocity), so that its shape does not move",
                        ));
                    }
                }
            }
        }
        for (i, c) in self.capsules.iter().enumerate() {
            c.validate(&format!("capsules[{i}]"))?;
        }
        Ok(())
    }
}
