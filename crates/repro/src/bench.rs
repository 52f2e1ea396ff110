//! `repro bench …`: timed runs of reference problems.

use anyhow::{Context, Result};
use clap::{Subcommand, ValueEnum};
use dem::driver::Driver;
use dem::reference::{DrumModel, ReferenceDrum};
use std::time::Instant;

#[derive(Copy, Clone, Debug, ValueEnum)]
pub enum Model {
    Hooke,
    Hertz,
}

#[derive(Copy, Clone, Debug, ValueEnum)]
pub enum Walls {
    /// The analytic rotating cylinder and end planes.
    Analytic,
    /// The drum as one triangle mesh that really rotates (the STL drum of
    /// shared/bench: 72 × 24 mantle quads, end caps of 4 mm triangles).
    Mesh,
}

#[derive(Subcommand)]
pub enum BenchCmd {
    /// Planning + cache check of a no-op `repro run`: builds a synthetic
    /// random-walker pipeline of about TASKS tasks in a temporary directory,
    /// runs it once, then times full no-op runs (load, plan, status of every
    /// task, lock) in this process. Prints noop_seconds=<median>.
    Noop {
        #[arg(long, default_value_t = 1000)]
        tasks: usize,
        #[arg(long, default_value_t = 5)]
        repeat: usize,
        /// Build the pipeline in DIR and keep it (and its store) afterwards,
        /// so that a later run with the same --tasks skips the first fill
        /// (default: a temporary directory, removed at the end).
        #[arg(long, value_name = "DIR")]
        dir: Option<std::path::PathBuf>,
    },
    /// The reference rotating drum of shared/bench (16,000 spheres, Fr = 1),
    /// timed from a settled, rotating state. Prints particle_steps_per_s= and state_hash=.
    Drum {
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Timed steps.
        #[arg(long, default_value_t = 3000)]
        steps: u64,
        #[arg(long, value_enum, default_value_t = Model::Hooke)]
        model: Model,
        /// The drum's walls; the bed is prepared with the analytic walls
        /// either way and moved, particles only, into the mesh drum.
        #[arg(long, value_enum, default_value_t = Walls::Analytic)]
        walls: Walls,
        /// Untimed steps, as the LIGGGHTS deck: settling and spin-up (Hooke,
        /// bench/liggghts/in.fill), then warm steps in the timed model (in.bench nspin).
        #[arg(long, default_value_t = 8000)]
        settle_steps: u64,
        #[arg(long, default_value_t = 40000)]
        spin_steps: u64,
        #[arg(long, default_value_t = 500)]
        warm_steps: u64,
        /// Number of particles (default: the reference 16,000). Another count
        /// runs a longer drum at the same fill and Fr: the prepared 16,000-
        /// sphere bed repeated along the axis, cut at N (the scaling
        /// benchmark: the work per particle-step stays that of the reference).
        #[arg(long)]
        particles: Option<usize>,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Do not read or write the prepared state under target/repro-bench/
        /// (by default the settled, spun-up bed is prepared once and reused, so
        /// that every timed run starts from the same bytes).
        #[arg(long)]
        no_cache: bool,
        /// Write a full checkpoint (`World::save_state`, to
        /// target/repro-bench/checkpoint.world) every this many seconds of
        /// the timed steps (0: at every chance, every 64 steps), and report
        /// what they cost. The state does not change (same state_hash).
        #[arg(long, value_name = "SECONDS")]
        checkpoint_every: Option<f64>,
    },
    /// The cost of rounded-cap rectangles against disks (issue #13): the
    /// same 2D box of N particles on a lattice, settled under gravity (50 m/s²), once
    /// as disks (d ∈ [1, 2] mm) and once as the rcr inscribed in them
    /// (η = 0.7), at one Δt (the rcr's). Prints each rate
    /// (disks_particle_steps_per_s=, rcr_particle_steps_per_s=), contacts
    /// per particle, and rcr_cost_over_disks=.
    Shapes {
        #[arg(long)]
        threads: Option<usize>,
        #[arg(long, default_value_t = 4000)]
        particles: usize,
        /// Timed steps.
        #[arg(long, default_value_t = 5000)]
        steps: u64,
        /// Untimed settling steps.
        #[arg(long, default_value_t = 80000)]
        settle_steps: u64,
        /// Settle both beds anew instead of reading them from
        /// target/repro-bench/ (where a settled bed is kept as a world
        /// checkpoint, so that successive builds time the same bed).
        #[arg(long)]
        no_cache: bool,
    },
}

/// Writes world checkpoints during the timed steps and times them.
struct BenchCheckpoints {
    every: f64,
    last: Instant,
    path: std::path::PathBuf,
    count: u64,
    seconds: f64,
    bytes: usize,
}

impl dem::checkpoint::Checkpointer<dem::Dim3> for BenchCheckpoints {
    fn due(&mut self, _run_step: u64) -> bool {
        self.last.elapsed().as_secs_f64() >= self.every
    }
    fn save(
        &mut self,
        w: &dem::World<dem::Dim3>,
        _step: u64,
        _observers: Vec<Vec<u8>>,
    ) -> std::result::Result<(), dem::sink::SinkError> {
        let t = Instant::now();
        let b = w.save_state();
        store::write_atomic(&self.path, &b)?;
        self.seconds += t.elapsed().as_secs_f64();
        self.count += 1;
        self.bytes = b.len();
        self.last = Instant::now();
        Ok(())
    }
}

pub fn run(cmd: BenchCmd) -> Result<i32> {
    match cmd {
        BenchCmd::Noop { tasks, repeat, dir } => noop(tasks, repeat, dir),
        BenchCmd::Shapes {
            threads,
            particles,
            steps,
            settle_steps,
            no_cache,
        } => {
            let mut b = rayon::ThreadPoolBuilder::new();
            if let Some(t) = threads {
                if let Err(e) = crate::check_threads(t) {
                    eprintln!("error: --threads {e}");
                    return Ok(2);
                }
                b = b.num_threads(t);
            }
            if particles == 0 {
                eprintln!("error: --particles 0: give at least one particle");
                return Ok(2);
            }
            let pool = b.build().context("thread pool")?;
            let nthreads = pool.current_num_threads();
            pool.install(|| shapes(nthreads, particles, steps, settle_steps, no_cache))
        }
        BenchCmd::Drum {
            threads,
            steps,
            model,
            walls,
            settle_steps,
            spin_steps,
            warm_steps,
            particles,
            seed,
            no_cache,
            checkpoint_every,
        } => {
            if let Some(e) = checkpoint_every
                && !(e.is_finite() && e >= 0.0)
            {
                eprintln!("error: --checkpoint-every {e}: give seconds ≥ 0");
                return Ok(2);
            }
            let mut b = rayon::ThreadPoolBuilder::new();
            if let Some(t) = threads {
                if let Err(e) = crate::check_threads(t) {
                    eprintln!("error: --threads {e}");
                    return Ok(2);
                }
                b = b.num_threads(t);
            }
            let pool = b.build().context("thread pool")?;
            let nthreads = pool.current_num_threads();
            pool.install(|| -> Result<i32> {
                // the bed is always the reference drum's; another particle
                // count is that bed repeated in a longer drum at the same
                // fill and Fr (`ReferenceDrum::lengthened`)
                let mut drum = ReferenceDrum::default();
                if particles == Some(0) {
                    eprintln!("error: --particles 0: give at least one particle");
                    return Ok(2);
                }
                let dm = match model {
                    Model::Hooke => DrumModel::Hooke,
                    Model::Hertz => DrumModel::Hertz,
                };
                let t0 = Instant::now();
                // the prepared Hooke bed as a full world checkpoint
                // (`World::save_state`: histories, list and pending kick
                // included), so that a run from the cache and a run that
                // prepares the bed itself go through the same bytes
                let cache = std::path::PathBuf::from(format!(
                    "target/repro-bench/drum-n{}-seed{seed}-settle{settle_steps}-spin{spin_steps}.world",
                    drum.particles
                ));
                let cached = (!no_cache)
                    .then(|| std::fs::read(&cache).ok())
                    .flatten()
                    .and_then(|bytes| {
                        let mut w = drum.world(DrumModel::Hooke);
                        match w.restore_state(&bytes) {
                            Ok(()) => Some(w),
                            Err(e) => {
                                eprintln!("note: {} is not usable ({e}): preparing the bed again", cache.display());
                                None
                            }
                        }
                    });
                let mut w = match cached {
                    Some(w) => w,
                    None => {
                        let w = drum.prepared(DrumModel::Hooke, seed, settle_steps, spin_steps)?;
                        if !no_cache {
                            store::write_atomic(&cache, &w.save_state())?;
                        }
                        w
                    }
                };
                if let Some(n) = particles.filter(|&n| n != drum.particles) {
                    let (long, lw) = drum.lengthened(&w, n, DrumModel::Hooke)?;
                    drum = long;
                    w = lw;
                }
                if let Walls::Mesh = walls {
                    // the same particles (ids, positions, velocities, spins)
                    // in the rotating mesh drum; springs start anew. The
                    // mantle keeps the STL drum's 80 mm / 24 rings per
                    // length when the drum is longer.
                    let rings = (24.0 * drum.length / ReferenceDrum::default().length).round() as usize;
                    let mut m = drum.mesh_world(DrumModel::Hooke, drum.drum_mesh(72, rings.max(1), 0.004));
                    for p in &w.particles() {
                        m.add_particle(p.into());
                    }
                    drum.spin(&mut m, drum.omega);
                    w = m;
                }
                drum.use_model(&mut w, dm)?;
                Driver::new().run(&mut w, Some(warm_steps))?;
                let prep = t0.elapsed().as_secs_f64();
                let rebuilds0 = w.rebuilds();
                w.set_record_contacts(false);
                // The timed steps run through the driver too, not a tight loop of
                // World::step: with no observers its overhead is a few branches
                // per step next to a step of 16,000 particles, and the rate
                // measured with the driver equals the former loop's within the
                // run-to-run noise, so a second step loop would buy nothing.
                let mut cks = checkpoint_every.map(|every| BenchCheckpoints {
                    every,
                    last: Instant::now(),
                    path: "target/repro-bench/checkpoint.world".into(),
                    count: 0,
                    seconds: 0.0,
                    bytes: 0,
                });
                let t1 = Instant::now();
                {
                    let mut d = Driver::new();
                    if let Some(c) = cks.as_mut() {
                        d = d.checkpoints(c);
                    }
                    d.run(&mut w, Some(steps))?;
                }
                let wall = t1.elapsed().as_secs_f64();
                let rate = (w.len() as f64 * steps as f64) / wall;
                println!(
                    "bench drum model={model:?} walls={walls:?} threads={nthreads} particles={} steps={steps} dt={:e} prep_s={prep:.2} timed_s={wall:.3} rebuilds={} touching_pairs={} list_pairs={} remote_fraction={:.3} isa={}",
                    w.len(),
                    w.dt(),
                    w.rebuilds() - rebuilds0,
                    w.touching_pairs(),
                    w.list_stats().0,
                    w.list_stats().1,
                    dem::isa::active()
                );
                println!("particle_steps_per_s={rate:.0}");
                if let Some(c) = &cks {
                    let each = c.seconds / c.count.max(1) as f64;
                    println!(
                        "checkpoints={} checkpoint_s_each={each:.4} checkpoint_bytes={} slowdown_at_600s={:.2e}",
                        c.count,
                        c.bytes,
                        each / 600.0
                    );
                }
                println!("state_hash={}", store::hash_bytes(&w.state_bytes()));
                Ok(0)
            })
        }
    }
}

/// A 2D box of `n` particles on a lattice (sizes seeded), all disks or all
/// the rcr inscribed in them, settled and then timed.
fn shape_box(n: usize, rcr: bool) -> Result<dem::World<dem::Dim2>> {
    use dem::contact::{Material, PairParams, PairTable, TangentialDamping};
    use dem::{Dim, Dim2, MassModel, ParticleInit, Plane, Shape, WorldConfig};
    let (d_min, kn, density) = (1e-3, 1e7, 2500.0);
    let mut t = PairTable::new(1);
    t.set(
        0,
        0,
        PairParams::linear(kn, 0.5 * kn, 0.3, 0.5, TangentialDamping::EqualNormal),
    );
    // the lightest particle: the smallest rcr
    let r0 = 0.5 * d_min;
    let m_min = density * Shape::rcr_area(1.4 * r0, 0.3 * r0);
    let cfg = WorldConfig::<Dim2> {
        dt: 0.1 * (m_min / kn).sqrt(),
        // a strong gravity settles the bed in fewer steps; what is timed
        // is the settled bed's contacts
        gravity: Dim2::vec_from3([0.0, -50.0, 0.0]),
        mass_model: MassModel::Disk { thickness: 1.0 },
        ..Default::default()
    };
    let mat = Material {
        density,
        youngs_modulus: 1.0,
        poisson_ratio: 0.0,
    };
    let mut w = dem::World::new(cfg, t, vec![mat]);
    // four times wider than high: a short fall (the rcr's thin caps
    // overlap by v√(m/k_n) on landing)
    let nx = ((4.0 * n as f64).sqrt().ceil() as usize).max(1);
    let cell = 2.2 * d_min;
    let width = nx as f64 * cell;
    w.add_wall(
        Box::new(Plane::new(
            Dim2::vec_from3([0.0; 3]),
            Dim2::vec_from3([1.0, 0.0, 0.0]),
        )),
        0,
    );
    w.add_wall(
        Box::new(Plane::new(
            Dim2::vec_from3([0.0; 3]),
            Dim2::vec_from3([0.0, 1.0, 0.0]),
        )),
        0,
    );
    w.add_wall(
        Box::new(Plane::new(
            Dim2::vec_from3([width, 0.0, 0.0]),
            Dim2::vec_from3([-1.0, 0.0, 0.0]),
        )),
        0,
    );
    let mut rng = dem::rng::Rng::new(1);
    for k in 0..n {
        let d = d_min / (1.0 - 0.5 * rng.uniform());
        // each particle jittered inside its lattice cell: without it the
        // disks fall in exact columns and stack one on another (a bed of
        // columns, two contacts a disk), not a packing
        let slack = 0.5 * (cell - d);
        let (jx, jy) = (
            slack * (2.0 * rng.uniform() - 1.0),
            slack * (2.0 * rng.uniform() - 1.0),
        );
        let x = [
            cell * ((k % nx) as f64 + 0.5) + jx,
            cell * ((k / nx) as f64 + 0.5) + jy,
            0.0,
        ];
        let angle = std::f64::consts::PI * rng.uniform();
        let p = ParticleInit {
            id: k as u64,
            position: Dim2::vec_from3(x),
            velocity: Dim2::vec_from3([0.0; 3]),
            omega: 0.0,
            radius: 0.5 * d,
            species: 0,
            tag: 0,
        };
        if rcr {
            let r = 0.5 * d;
            let shape = Shape::Rcr {
                length: 1.4 * r,
                cap_radius: 0.3 * r,
            };
            w.add_shaped_particle(p, shape, dem::Rot2::from_angle(angle))?;
        } else {
            w.add_particle(p);
        }
    }
    Ok(w)
}

fn shapes(threads: usize, n: usize, steps: u64, settle: u64, no_cache: bool) -> Result<i32> {
    let mut rates = vec![];
    for (name, rcr) in [("disks", false), ("rcr", true)] {
        let mut w = shape_box(n, rcr)?;
        w.set_record_contacts(false);
        // the settled bed as a full world checkpoint, as for the drum: a
        // cached run and one that settles the bed go through the same bytes
        let cache = std::path::PathBuf::from(format!(
            "target/repro-bench/shapes-jittered-{name}-n{n}-settle{settle}.world"
        ));
        let cached = (!no_cache)
            .then(|| std::fs::read(&cache).ok())
            .flatten()
            .and_then(|bytes| match w.restore_state(&bytes) {
                Ok(()) => Some(()),
                Err(e) => {
                    eprintln!(
                        "note: {} is not usable ({e}): settling the bed again",
                        cache.display()
                    );
                    None
                }
            });
        if cached.is_none() {
            w = shape_box(n, rcr)?;
            w.set_record_contacts(false);
            Driver::new().run(&mut w, Some(settle))?;
            if !no_cache {
                store::write_atomic(&cache, &w.save_state())?;
            }
        }
        let rebuilds0 = w.rebuilds();
        let t0 = Instant::now();
        Driver::new().run(&mut w, Some(steps))?;
        let wall = t0.elapsed().as_secs_f64();
        let rebuilds = w.rebuilds() - rebuilds0;
        let rate = (n as u64 * steps) as f64 / wall;
        let z = w.contact_counts().iter().map(|&c| c as f64).sum::<f64>() / n as f64;
        println!(
            "bench shapes {name} threads={threads} particles={n} steps={steps} dt={:e} timed_s={wall:.3} contacts_per_particle={z:.2} list_pairs={} rebuilds={rebuilds} isa={} shaped_pairs={}",
            w.dt(),
            w.list_stats().0,
            dem::isa::active(),
            if dem::world::shaped_lanes_on() {
                "lanes"
            } else {
                "scalar"
            }
        );
        println!("{name}_particle_steps_per_s={rate:.0}");
        println!("{name}_state_hash={}", store::hash_bytes(&w.state_bytes()));
        rates.push(rate);
    }
    println!("rcr_cost_over_disks={:.3}", rates[0] / rates[1]);
    Ok(0)
}

fn noop(tasks: usize, repeat: usize, keep: Option<std::path::PathBuf>) -> Result<i32> {
    let dir = keep.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!("repro-noop-{}-{tasks}", std::process::id()))
    });
    if keep.is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    }
    std::fs::create_dir_all(dir.join("experiments"))?;
    // 2 tasks per point plus one aggregate
    let points = (tasks.saturating_sub(1) / 2).max(1);
    let ds: Vec<String> = (0..points)
        .map(|k| format!("{:e}", 1e-3 * (1.0 + k as f64 * 1e-3)))
        .collect();
    std::fs::write(
        dir.join("pipeline.yaml"),
        "experiments: [experiments/walkers.yaml]\ndefault_profile: quick\n",
    )?;
    std::fs::write(
        dir.join("experiments/walkers.yaml"),
        format!(
            "name: walkers\nstudy: random_walkers\nparameters:\n  walkers: 2\n  D: 1.0e-3\n  dt: 0.01\n  steps: 30\n  frame_every: 10\ngrid:\n  cartesian:\n    D: [{}]\n",
            ds.join(", ")
        ),
    )?;
    let file = dir.join("pipeline.yaml");
    let t0 = Instant::now();
    let first = crate::pipe::run_quiet(&file)?;
    eprintln!(
        "first run: {} tasks in {:.1} s",
        first,
        t0.elapsed().as_secs_f64()
    );
    let mut times = vec![];
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        let ran = crate::pipe::run_quiet(&file)?;
        times.push(t.elapsed().as_secs_f64());
        anyhow::ensure!(ran == 0, "no-op run ran {ran} tasks");
    }
    times.sort_by(|a, b| a.partial_cmp(b).unwrap());
    println!(
        "bench noop tasks={} repeat={} min_s={:.4} max_s={:.4}",
        points * 2 + 1,
        times.len(),
        times[0],
        times[times.len() - 1]
    );
    println!("noop_seconds={:.4}", times[times.len() / 2]);
    if keep.is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    }
    Ok(0)
}
