//! The engine: `Engine::new(model, state)` → `run(n)` → `snapshot()`. It owns the state and the
//! tables and orchestrates one step of the modified velocity-Verlet scheme (`integrate/`); the
//! physics is in the modules it calls:
//!
//! 1. the drift (`integrate/drift.rs`) with the wall-crossing rule (`walls/crossing.rs`), then
//!    the bounce-back of impermeable membranes (`membranes/bounce.rs`);
//! 2. the rebuild of the Verlet list where its rule asks for one (`neighbors/verlet.rs`: a
//!    particle moved more than skin/2 since the last rebuild, measured from the middle of all
//!    the displacements, or the step is a multiple of `sort_every`), which also sorts the state
//!    arrays into cell order. The drift does the rule's first pass as it goes (`Reach`), but
//!    for the bounce-back's candidates, added here once they have moved, and the second pass
//!    runs only where the range's corners could fail it;
//! 3. the forces at the predicted velocities (`integrate/predict.rs`): the list's pair loop
//!    (`neighbors/verlet.rs`, evaluated by `pairs.rs` with the kernel of `forces/fdpd.rs`), the
//!    long pairs (`neighbors/long.rs`), the membranes (`membranes/`), the walls and the body
//!    force (`forces/wall.rs`; particles beyond the wall cutoff by a quiet cell, flagged by
//!    the drift, skip the wall search unless a rebuild permuted the arrays since);
//! 4. the second half-kick (`integrate/kick.rs`), the binned fields.
//!
//! Inside one `run`, every step but the last ends with a fused tail: each chunk of 1 024
//! particles is kicked, drifted for the next step and predicted for it in one task
//! (`Drift::run_tail`), which saves two parallel regions a step (two threads: fdpd-walls
//! 21.5 → 20.0 ns, bench/RESULTS.md). The next step then predicts again only the particles
//! the bounce-back moved, or every particle after a rebuild (whose re-sort uses the
//! workspace); a step whose fields sample the kicked state ends unfused. Per particle the
//! operations are those of the three passes, so the bits are the same
//! (`tests/capsule.rs`, `the_fused_step_tail_is_the_separate_passes`).
//!
//! Every sum is taken in an order that does not depend on the thread count (`parallel.rs`), so
//! trajectories are bitwise equal on any number of threads. `oracle.rs` computes the same
//! forces by brute force for the tests.

use crate::domain::Domain;
use crate::error::{invalid_model, invalid_state, Result};
use crate::forces::wall::WallCtx;
use crate::forces::{PairParams, WallParams};
use crate::ids::IdIndex;
use crate::integrate::drift::{Drift, Drifted};
use crate::integrate::kick::{store_forces, Kick};
use crate::integrate::predict::{predict, Predictor};
use crate::membranes::beads::Beads;
use crate::membranes::{self, bounce, Membrane};
use crate::model::Model;
use crate::neighbors::cells::Grid;
use crate::neighbors::long::{grid_table, LongPairs};
use crate::neighbors::verlet::{PairSetup, Pos4, Reach, VerletList};
use crate::neighbors::work::Work;
use crate::observe::{self, Fields, Thermo};
use crate::oracle;
use crate::pairs;
use crate::parallel::{Pool, SyncPtr};
use crate::state::State;
use crate::walls::Walls;

/// A running simulation.
pub struct Engine {
    model: Model,
    nk: usize,
    params: Vec<PairParams>,
    transverse: bool,
    wall: WallParams,
    walls: Walls,
    /// The neighbour list (it also keeps the state arrays in its cell order).
    list: VerletList,
    /// Whether the AVX2 paths may run (false forces the scalar paths; same bits either way).
    simd: bool,
    pool: Pool,
    threads: usize,
    max_disp2: f64,
    st: State,
    step: u64,
    crossings: u64,
    virial: f64,
    fields: Option<Fields>,
    work: Work,
    /// The pair table of the list loop: long pairs masked (they are searched apart).
    grid_params: Vec<PairParams>,
    /// The kind pairs beyond the grid cell and their particles (searched apart).
    long: LongPairs,
    /// Array index of each identifier (u32::MAX for unused identifiers).
    index_of_id: IdIndex,
    /// Which capsule and ring place each identifier has.
    beads: Beads,
    /// The bounce-back of impermeable membranes (scratch kept between steps).
    bouncer: bounce::Bouncer,
    /// Reflections off impermeable membranes since this engine was built.
    bounce_stats: bounce::BounceStats,
    /// Per particle, 1 where its position is in a far quiet cell (`Walls::is_far`; written
    /// by the drift; `forces/wall.rs` skips the wall search there). Valid for the forces of a
    /// step only if no rebuild permuted the arrays after the drift.
    far_from_walls: Vec<u8>,
    /// Whether the last force evaluation left the body force to the kick: of the particles
    /// flagged in `far_from_walls` (`WallCtx::add_forces`), or of every particle in a box
    /// without walls (no wall pass).
    body_in_kick: bool,
    /// The bounce candidates of the next step's drift, when the last step's fused tail has
    /// done it (only between the steps of one `run`).
    pending: Option<Drifted>,
}

impl Engine {
    /// Builds an engine. With `recompute_forces` the forces and torques of `state` are replaced
    /// by an evaluation at the current positions and velocities (noise of step `step`); without
    /// it they are taken as given (restart from a checkpoint, bitwise). The neighbour list is
    /// rebuilt from the state's reference positions `x_ref`, `y_ref` when it has them (and they
    /// are still valid), so that a checkpoint continues bitwise; otherwise from the positions.
    /// Either way the engine sorts the arrays into its cell order (use `id` for identity).
    pub fn new(
        model: Model,
        mut state: State,
        step: u64,
        threads: usize,
        recompute_forces: bool,
    ) -> Result<Engine> {
        model.validate()?;
        if threads == 0 {
            return Err(invalid_model("threads", "must be >= 1"));
        }
        let nk = model.kinds.len();
        if recompute_forces {
            let n = state.x.len();
            state.fx = vec![0.0; n];
            state.fy = vec![0.0; n];
            state.torque = vec![0.0; n];
        }
        state.validate(nk)?;
        // the engine keeps these buffers for its lifetime
        state.shrink_to_fit();
        let grid = Grid::new(&model);
        let walls = Walls::of_model(&model, grid.ncx, grid.ncy);
        let pool = Pool::new(threads)?;
        let min_cut = model
            .pairs
            .iter()
            .map(|p| p.r_cut)
            .fold(model.wall.r_cut, f64::min);
        let transverse = model.pairs.iter().any(|p| p.gamma_perp > 0.0);
        let n = state.len();
        let params = PairParams::table(&model);
        let (grid_params, long) = grid_table(&model, &params);
        let max_id = state.id.iter().copied().max().unwrap_or(0) as usize;
        if max_id > 16 * n + 1024 {
            return Err(invalid_state(
                "id",
                format!("identifiers must be dense (largest {max_id} for {n} particles)"),
            ));
        }
        let long = LongPairs::new(nk, long, &state);
        let capsule_ids = model
            .capsules
            .iter()
            .flat_map(|c| c.bead_ids.iter().chain(std::iter::once(&c.centre_id)));
        let index_of_id = IdIndex::new(capsule_ids.chain(long.ids()).copied(), &state.id);
        let beads = Beads::new(&model, &index_of_id)?;
        let list = VerletList::new(&model);
        let mut e = Engine {
            grid_params,
            long,
            index_of_id,
            beads,
            bouncer: bounce::Bouncer::default(),
            bounce_stats: bounce::BounceStats::default(),
            params,
            wall: WallParams::of(&model),
            nk,
            transverse,
            walls,
            list,
            simd: true,
            pool,
            threads,
            max_disp2: (0.25 * min_cut).powi(2),
            st: state,
            step,
            crossings: 0,
            virial: 0.0,
            fields: None,
            work: Work::default(),
            far_from_walls: vec![0; n],
            body_in_kick: false,
            pending: None,
            model,
        };
        e.check_positions()?;
        if !e.model.spin {
            e.st.spin.iter_mut().for_each(|w| *w = 0.0);
        }
        let from_ref = !e.st.x_ref.is_empty();
        e.rebuild_list(from_ref);
        if from_ref && e.list.needs_rebuild(&e.pool, &e.st, Domain::of(&e.model)) {
            e.rebuild_list(false);
        }
        if recompute_forces {
            e.compute_forces(0.0, false, false, false);
            store_forces(&mut e.st, &e.work, e.model.spin);
        }
        Ok(e)
    }

    /// Rebuilds the neighbour list, which sorts the arrays into its cell order (`from_ref`:
    /// from the reference positions), and re-indexes the identifiers.
    fn rebuild_list(&mut self, from_ref: bool) {
        // the workspace is dead between steps (the next predictor rewrites it): the re-sort
        // keeps its order and gathers in the workspace's buffers instead of its own
        let (scratch, order) = self.work.sort_buffers(self.st.len());
        self.list.rebuild(
            &self.pool,
            self.threads,
            &mut self.st,
            from_ref,
            self.simd,
            scratch,
            order,
        );
        self.index_of_id.refresh(&self.st.id);
    }

    /// The bytes of the engine's per-particle buffers, by part (their capacities: what the
    /// allocator holds for them), and the neighbour list's entries, for the memory figures of
    /// `bench/RESULTS.md`: ("state", "workspace", "pair lists", "cells", "identifiers",
    /// "capsule table", "wall flags").
    pub fn heap_bytes(&self) -> Vec<(&'static str, usize)> {
        let (lists, cells) = self.list.heap_bytes();
        vec![
            ("state", self.st.heap_bytes()),
            ("workspace", self.work.heap_bytes()),
            ("pair lists", lists),
            ("cells", cells),
            ("identifiers", self.index_of_id.heap_bytes()),
            ("capsule table", self.beads.heap_bytes()),
            ("wall flags", self.far_from_walls.capacity()),
        ]
    }

    /// Entries of the neighbour list (each listed pair once, and each particle's own entries
    /// that fill its last group of four).
    pub fn list_entries(&self) -> usize {
        self.list.entries()
    }

    /// Rebuilds of the neighbour list since this engine was built (the one at construction
    /// included).
    pub fn list_rebuilds(&self) -> u64 {
        self.list.rebuilds()
    }

    /// Forbids (false) or allows (true, the default) the AVX2 paths of the pair loop; the bits
    /// are the same either way (the tests compare them).
    #[doc(hidden)]
    pub fn set_simd(&mut self, simd: bool) {
        self.simd = simd;
    }

    fn check_positions(&self) -> Result<()> {
        let m = &self.model;
        for i in 0..self.st.len() {
            let (x, y) = (self.st.x[i], self.st.y[i]);
            let id = self.st.id[i];
            if !(0.0..m.lx).contains(&x)
                || !(0.0..=m.ly).contains(&y)
                || (m.periodic_y && y >= m.ly)
            {
                return Err(invalid_state(
                    "x",
                    format!(
                        "particle {id} at ({x}, {y}) is outside the box [0, {}) x [0, {})",
                        m.lx, m.ly
                    ),
                ));
            }
            if self.walls.contains(x, y) {
                return Err(invalid_state(
                    "x",
                    format!("particle {id} at ({x}, {y}) is inside a wall"),
                ));
            }
        }
        Ok(())
    }

    /// The model this engine runs.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Current step number.
    pub fn step(&self) -> u64 {
        self.step
    }

    /// Number of worker threads.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// A copy of the state (arrays in the engine's current order, which is the cell order of
    /// the last list rebuild; use `id` for identity), with the reference positions of that
    /// rebuild (`x_ref`, `y_ref`), which a bitwise restart needs.
    pub fn snapshot(&self) -> State {
        self.st.clone()
    }

    /// Borrow the state.
    pub fn state(&self) -> &State {
        &self.st
    }

    /// Changes the time step (soft start); σ/√Δt is recomputed.
    pub fn set_dt(&mut self, dt: f64) -> Result<()> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(invalid_model(
                "dt",
                format!("must be a finite number > 0, got {dt}"),
            ));
        }
        self.model.dt = dt;
        self.params = PairParams::table(&self.model);
        self.grid_params = grid_table(&self.model, &self.params).0;
        self.wall = WallParams::of(&self.model);
        Ok(())
    }

    /// Changes the body force.
    pub fn set_body_force(&mut self, f: [f64; 2]) -> Result<()> {
        if !(f[0].is_finite() && f[1].is_finite()) {
            return Err(invalid_model("body_force", "must be finite"));
        }
        self.model.body_force = f;
        Ok(())
    }

    /// Starts accumulating binned fields on an `nx` × `ny` grid every `every` steps.
    pub fn enable_fields(&mut self, nx: usize, ny: usize, every: u64) -> Result<()> {
        if nx == 0 || ny == 0 || every == 0 {
            return Err(invalid_model("fields", "bins and interval must be >= 1"));
        }
        self.fields = Some(Fields::new(nx, ny, self.nk, every));
        Ok(())
    }

    /// The binned field sums accumulated so far (None if not enabled).
    pub fn fields(&self) -> Option<&Fields> {
        self.fields.as_ref()
    }

    /// Restores saved field sums (resume); the length must match the enabled grid.
    pub fn restore_fields(&mut self, sums: &[f64], samples: u64) -> Result<()> {
        let Some(f) = self.fields.as_mut() else {
            return Err(invalid_state("fields", "fields are not enabled"));
        };
        if f.restore(sums, samples) {
            Ok(())
        } else {
            Err(invalid_state(
                "fields",
                format!(
                    "saved sums have {} entries, the grid needs {}",
                    sums.len(),
                    f.sums.len()
                ),
            ))
        }
    }

    /// Clears the field sums.
    pub fn reset_fields(&mut self) {
        if let Some(f) = self.fields.as_mut() {
            f.reset();
        }
    }

    /// Instantaneous thermodynamic sums.
    pub fn thermo(&self) -> Thermo {
        let mut t = observe::thermo(&self.st, self.model.mass, self.model.inertia);
        t.step = self.step;
        t.virial_sum = self.virial;
        t.wall_crossings = self.crossings;
        t
    }

    /// Wall crossings (particles mirrored back) since this engine was built.
    pub fn wall_crossings(&self) -> u64 {
        self.crossings
    }

    /// Advances `n` steps.
    pub fn run(&mut self, n: u64) -> Result<()> {
        // the steps run on a pool thread: their parallel regions fork inside the pool
        let pool = self.pool.clone();
        let out = pool.enter(|| {
            for k in 0..n {
                // every step but the last ends with the next one's drift (fused tail)
                self.step_once(k + 1 < n)?;
            }
            Ok(())
        });
        // a tail left by an error is not carried into the next call
        self.pending = None;
        out
    }

    /// One step. Its drift was done by the last step's fused tail when `pending` holds that
    /// drift's bounce candidates (and the velocity records are then this step's); with
    /// `fuse_next` the step ends with the next step's drift and predictor in one pass with its
    /// kick, chunk by chunk (the same operations on every particle as the separate passes, so
    /// the same bits), unless the binned fields sample the kicked state first.
    fn step_once(&mut self, fuse_next: bool) -> Result<()> {
        let dt = self.model.dt;
        let domain = Domain::of(&self.model);
        let has_walls = !self.model.polylines.is_empty();
        let lambda_dt = self.model.lambda * dt;
        let ((candidates, reach), mut fresh) = match self.pending.take() {
            Some(d) => (d, true),
            None => (self.drift(domain, false)?, false),
        };
        if self.bouncer.is_active() {
            self.resolve_bounce(&candidates);
            // the bounce-back moved some candidates: their flags and records again
            let pred = Predictor::of(&self.model, lambda_dt);
            for c in &candidates {
                let i = c.index as usize;
                if has_walls {
                    self.far_from_walls[i] = self.walls.is_far(self.st.x[i], self.st.y[i]) as u8;
                }
                if fresh {
                    pred.again(&self.st, &mut self.work, i);
                }
            }
        }
        // the drift did the rebuild test's first pass but for the bounce-back's candidates
        let vector = pairs::simd_path() == pairs::SimdPath::Avx512;
        let reach = reach.map(|q| {
            candidates.iter().fold(q, |q, c| {
                let i = c.index as usize;
                q.join(Reach::of(Pos4::of(&self.st, i..i + 1), domain, vector))
            })
        });
        self.step += 1;
        let mut flags_valid = has_walls;
        if self.step.is_multiple_of(self.model.sort_every)
            || match reach {
                Some(q) => self
                    .list
                    .needs_rebuild_from(&self.pool, &self.st, domain, q),
                None => self.list.needs_rebuild(&self.pool, &self.st, domain),
            }
        {
            // the re-sort uses the workspace as scratch: the records are predicted again
            self.rebuild_list(false);
            flags_valid = false;
            fresh = false;
        }
        self.compute_forces(lambda_dt, flags_valid, fresh, true);
        let sample = self
            .fields
            .as_ref()
            .is_some_and(|f| self.step.is_multiple_of(f.every));
        if fuse_next && !sample {
            self.pending = Some(self.drift(domain, true)?);
            return Ok(());
        }
        self.kick().apply(&self.pool, &mut self.st, &self.work);
        if let Some(f) = self.fields.as_mut() {
            if self.step.is_multiple_of(f.every) {
                f.accumulate(&self.st, domain.lx, domain.ly);
            }
        }
        Ok(())
    }

    /// The half-kick of the forces just computed: with the far particles' body force where the
    /// wall pass left it out (`compute_forces`).
    fn kick(&mut self) -> Kick {
        let kick = Kick::of(&self.model);
        if !self.body_in_kick {
            return kick;
        }
        if self.model.polylines.is_empty() {
            return kick.with_body_everywhere(self.model.body_force);
        }
        assert!(self.far_from_walls.len() >= self.st.len());
        let far = SyncPtr(self.far_from_walls.as_mut_ptr());
        kick.with_body(far, self.model.body_force)
    }

    /// The drift that begins step `self.step + 1` (physics.md §3's first line, the crossing
    /// rule and the wall flags); with `tail`, each chunk is first kicked with step
    /// `self.step`'s forces and then predicted for the next step (the fused tail of
    /// [`Engine::step_once`]). Returns the bounce-back's candidates and the rebuild test's
    /// first pass over the other particles.
    fn drift(&mut self, domain: Domain, tail: bool) -> Result<Drifted> {
        let dt = self.model.dt;
        self.begin_bounce(domain);
        let wall_velocity: Vec<[f64; 2]> =
            self.model.polylines.iter().map(|p| p.velocity).collect();
        let has_walls = !self.model.polylines.is_empty();
        self.far_from_walls.resize(self.st.len(), 0);
        // the tail's kick reads a chunk's flags before its drift writes them (`run_tail`)
        let kick = self.kick();
        let drift = Drift {
            dt,
            half_dt2_m: 0.5 * dt * dt * (1.0 / self.model.mass),
            max_disp2: self.max_disp2,
            step: self.step,
            domain,
            walls: &self.walls,
            has_walls,
            wall_velocity: &wall_velocity,
            bouncer: &self.bouncer,
            far: has_walls.then_some(SyncPtr(self.far_from_walls.as_mut_ptr())),
            path: if self.simd {
                pairs::simd_path()
            } else {
                pairs::SimdPath::Scalar
            },
        };
        if !tail {
            return drift.run(&self.pool, &mut self.st, &mut self.crossings);
        }
        let pred = Predictor::of(&self.model, self.model.lambda * dt);
        drift.run_tail(
            &self.pool,
            &mut self.st,
            &mut self.crossings,
            (&kick, &pred),
            &mut self.work,
        )
    }

    /// Records the impermeable rings' start positions before a drift (physics.md §5.5).
    fn begin_bounce(&mut self, domain: Domain) {
        let ioi = &self.index_of_id;
        let rings: Vec<(Vec<usize>, usize)> = self
            .model
            .capsules
            .iter()
            .filter(|c| c.membrane == Membrane::Impermeable)
            .map(|c| {
                (
                    c.bead_ids.iter().map(|&id| ioi.of(id)).collect(),
                    ioi.of(c.centre_id),
                )
            })
            .collect();
        self.bouncer.begin(
            domain,
            &rings,
            &self.st.x,
            &self.st.y,
            self.max_disp2.sqrt(),
        );
    }

    /// Reflects the particles whose drift crossed an impermeable membrane (serial, in array
    /// order: the same on any thread count).
    fn resolve_bounce(&mut self, candidates: &[bounce::Candidate]) {
        let State {
            x, y, vx, vy, id, ..
        } = &mut self.st;
        let beads = &self.beads;
        let walls = &self.walls;
        let has_walls = !self.model.polylines.is_empty();
        let stats = self.bouncer.resolve(
            bounce::Particles { x, y, vx, vy },
            candidates,
            |i| beads.is_ring_bead(id[i]),
            |px, py| has_walls && walls.contains(px, py),
        );
        self.bounce_stats.bounces += stats.bounces;
        self.bounce_stats.fallbacks += stats.fallbacks;
        self.bounce_stats.failures += stats.failures;
    }

    /// Reflections off impermeable membranes since this engine was built: (reflections, of
    /// which needed a fallback position, particles left on the wrong side).
    pub fn membrane_bounces(&self) -> (u64, u64, u64) {
        let s = self.bounce_stats;
        (s.bounces, s.fallbacks, s.failures)
    }

    /// Identifiers of the particles (other than its own beads) inside the ring of capsule `c`
    /// (point in polygon, ring unwrapped about its centre bead), in identifier order.
    pub fn inside_capsule(&self, c: usize) -> Result<Vec<u32>> {
        let cap = self.model.capsules.get(c).ok_or_else(|| {
            invalid_model(
                "capsule",
                format!(
                    "no capsule {c} (the model has {})",
                    self.model.capsules.len()
                ),
            )
        })?;
        Ok(membranes::particles_inside(
            cap,
            c,
            Domain::of(&self.model),
            &self.st,
            &self.index_of_id,
            &self.beads,
        ))
    }

    /// Computes the predicted velocities (ṽ = v + λΔt F/m; `lambda_dt` = λΔt) and evaluates
    /// all forces into `work.f*` (the state's order) through the current list. `flags_valid`:
    /// `far_from_walls` holds the flags of the current positions (the drift's, no rebuild since).
    /// `for_kick`: the step's kick follows and may add the body force (`body_in_kick`), so that
    /// in a box without walls there is no wall pass at all.
    fn compute_forces(
        &mut self,
        lambda_dt: f64,
        flags_valid: bool,
        predicted: bool,
        for_kick: bool,
    ) {
        if !predicted {
            predict(&self.pool, &self.st, &self.model, lambda_dt, &mut self.work);
        }
        let setup = PairSetup {
            domain: Domain::of(&self.model),
            params: &self.grid_params,
            nk: self.nk,
            seed: self.model.seed,
            step: self.step,
            noise: self.model.noise,
            precision: self.model.pair_precision,
            transverse: self.transverse,
            simd: self.simd,
        };
        let mut virial = self
            .list
            .add_pair_forces(&self.pool, &self.st, &mut self.work, &setup);
        virial += self.long_pairs_and_membranes();
        let has_walls = !self.model.polylines.is_empty();
        if for_kick && !has_walls {
            // no walls: every particle's term is the body force alone, which the kick adds
            // (`Kick::with_body_everywhere`) as the wall pass would; the pass's virial is 0
            virial += 0.0;
            self.body_in_kick = true;
            self.virial = virial;
            return;
        }
        // walls and body force, per particle
        let wc = WallCtx::new(&self.walls, self.wall, &self.model, self.step);
        let far = flags_valid.then_some(self.far_from_walls.as_slice());
        virial += wc.add_forces(&self.pool, &self.st, &mut self.work, far);
        // the far particles' body force is the kick's to add (`add_forces`)
        self.body_in_kick = flags_valid && has_walls;
        self.virial = virial;
    }

    /// Long pairs (capsule–capsule, rc = 1.5; `neighbors/long.rs`) and the elastic membrane
    /// forces. Serial, in identifier order, so the sums do not depend on the thread count.
    /// Returns Σ r·F^C.
    fn long_pairs_and_membranes(&mut self) -> f64 {
        if self.long.is_empty() && self.model.capsules.is_empty() {
            return 0.0;
        }
        let ioi = &self.index_of_id;
        let index = |id: u32| ioi.of(id);
        let m = &self.model;
        let virial = self.long.add_forces(
            m,
            &self.params,
            &self.beads,
            self.step,
            index,
            &self.st,
            &mut self.work,
        );
        let f = &mut self.work.f;
        let (x, y) = (&self.st.x, &self.st.y);
        for cap in &m.capsules {
            let c = index(cap.centre_id);
            let beads: Vec<usize> = cap.bead_ids.iter().map(|&id| index(id)).collect();
            membranes::add_capsule_forces(cap, m.kbt, m.lx, c, &beads, x, y, |k, fx, fy| {
                f[k].add_xy(fx, fy)
            });
        }
        virial
    }

    /// Forces and torques at the current positions and velocities (no predictor), with the noise
    /// of the current step, through the neighbour list; the state's order. The state is not
    /// changed.
    pub fn evaluate_forces(&mut self) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        self.compute_forces(0.0, false, false, false);
        self.work.forces()
    }

    /// The test oracle (`oracle.rs`): the same forces by an O(N²) search over all pairs
    /// (minimum image), plus walls, body force and membranes; the state's order.
    pub fn evaluate_forces_bruteforce(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        oracle::forces(&oracle::System {
            model: &self.model,
            state: &self.st,
            params: &self.params,
            wall: &self.wall,
            walls: &self.walls,
            beads: &self.beads,
            index_of_id: &self.index_of_id,
            step: self.step,
        })
    }

    /// Signed distances of a point to every wall polyline (positive in the fluid).
    pub fn wall_distances(&self, x: f64, y: f64) -> Vec<f64> {
        self.walls.signed_distances(self.model.lx, x, y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A random fluid at ρ = 3 with random velocities and spins.
    fn fluid(m: &Model, seed: u64) -> State {
        let (mut at, mut speed) = (
            crate::testing::uniform(seed),
            crate::testing::uniform(!seed),
        );
        let n = (3.0 * m.lx * m.ly) as usize;
        let positions: Vec<(f64, f64)> = (0..n).map(|_| (at() * m.lx, at() * m.ly)).collect();
        crate::testing::particles(positions.into_iter(), || {
            [0.0; 3].map(|_: f64| 0.6 * (speed() - 0.5))
        })
    }

    /// In a box without walls a step has no wall pass: the kick adds the body force to every
    /// particle (`Kick::with_body_everywhere`). The kicked velocities, spins and stored forces
    /// are bitwise those of the wall pass's body force followed by a plain kick (the force
    /// evaluation outside a step), the slots lack exactly the body force, and a zero body
    /// force still turns a −0.0 force into +0.0 as the wall pass's addition did. On one and two
    /// threads, with and without spin.
    #[test]
    fn without_walls_the_kick_adds_the_body_force_as_the_wall_pass_did() {
        for (spin, threads, bf) in [
            (true, 1, [0.13, -0.07]),
            (false, 2, [0.13, -0.07]),
            (true, 2, [0.0, 0.0]),
        ] {
            let mut m = Model::paper_fluid(12.0, 9.0, true, vec![]);
            m.spin = spin;
            m.body_force = bf;
            let s = fluid(&m, 5);
            let lambda_dt = m.lambda * m.dt;
            let mut a = Engine::new(m.clone(), s.clone(), 0, threads, true).unwrap();
            let mut b = Engine::new(m, s, 0, threads, true).unwrap();
            a.compute_forces(lambda_dt, false, false, true);
            b.compute_forces(lambda_dt, false, false, false);
            assert!(a.body_in_kick && !b.body_in_kick);
            for k in 0..a.work.f.len() {
                let (fa, fb) = (a.work.f[k].0, b.work.f[k].0);
                assert_eq!((fa[0] + bf[0]).to_bits(), fb[0].to_bits(), "slot {k}");
                assert_eq!((fa[1] + bf[1]).to_bits(), fb[1].to_bits(), "slot {k}");
                assert_eq!((fa[2] + 0.0).to_bits(), fb[2].to_bits(), "slot {k}");
            }
            // a force that sums to −0.0 (the wall pass would have added the body force to it)
            a.work.f[3].0[0] = -0.0;
            b.work.f[3].0[0] = -0.0 + bf[0];
            for e in [&mut a, &mut b] {
                let kick = e.kick();
                kick.apply(&e.pool, &mut e.st, &e.work);
            }
            for (x, y) in [
                (&a.st.vx, &b.st.vx),
                (&a.st.vy, &b.st.vy),
                (&a.st.spin, &b.st.spin),
                (&a.st.fx, &b.st.fx),
                (&a.st.fy, &b.st.fy),
                (&a.st.torque, &b.st.torque),
            ] {
                let bits = |v: &Vec<f64>| v.iter().map(|w| w.to_bits()).collect::<Vec<_>>();
                assert_eq!(
                    bits(x),
                    bits(y),
                    "spin {spin}, {threads} threads, bf {bf:?}"
                );
            }
            if bf == [0.0, 0.0] {
                assert_eq!(a.st.fx[3].to_bits(), 0.0f64.to_bits(), "−0.0 + 0.0 is +0.0");
            }
        }
    }
}
