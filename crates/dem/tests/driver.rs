//! Tests of the simulation driver: observer schedules, contact recording, the
//! stop condition, the "touched since last cleared" flags, and settling
//! through the driver.

use dem::contact::{Material, PairParams, PairTable, TangentialDamping};
use dem::driver::{Driver, Observer, Outcome, RunPlan, Sample, Schedule};
use dem::math::{Dim, Dim3};
use dem::packing::{Region, Settle, SizeDistribution, random_insertion};
use dem::sink::{MemorySink, SinkError};
use dem::wall::Plane;
use dem::world::{ParticleInit, World, WorldConfig};
use nalgebra::Vector3;
use std::cell::RefCell;

fn mat() -> Material {
    Material {
        density: 1000.0,
        youngs_modulus: 1e8,
        poisson_ratio: 0.3,
    }
}

fn table(kn: f64, e: f64) -> PairTable {
    let mut t = PairTable::new(2);
    let p = PairParams::linear(kn, 0.3 * kn, e, 0.5, TangentialDamping::FromKt);
    t.set(0, 0, p);
    t.set(0, 1, p);
    t
}

fn particle(id: u64, x: [f64; 3], v: [f64; 3], r: f64) -> ParticleInit<Dim3> {
    ParticleInit {
        id,
        position: Dim3::vec_from3(x),
        velocity: Dim3::vec_from3(v),
        omega: Vector3::zeros(),
        radius: r,
        species: 0,
        tag: 0,
    }
}

/// Two touching spheres at rest, no gravity.
fn pair_world() -> World<Dim3> {
    let cfg = WorldConfig::<Dim3> {
        dt: 1e-5,
        ..Default::default()
    };
    let mut w = World::new(cfg, table(1e3, 0.5), vec![mat(), mat()]);
    w.add_particle(particle(0, [0.0; 3], [0.0; 3], 0.01));
    w.add_particle(particle(1, [0.0199, 0.0, 0.0], [0.0; 3], 0.01));
    w
}

/// Logs (name, run step, world step) of every firing into a shared log.
struct Logger<'l> {
    name: &'static str,
    schedule: Schedule,
    contacts: bool,
    log: &'l RefCell<Vec<(&'static str, u64, u64)>>,
}

impl Observer<Dim3> for Logger<'_> {
    fn schedule(&self) -> Schedule {
        self.schedule
    }
    fn needs_contacts(&self) -> bool {
        self.contacts
    }
    fn observe(&mut self, at: &mut Sample<'_, Dim3>) -> Result<(), SinkError> {
        if self.contacts {
            // panics unless the driver recorded this evaluation's forces
            assert_eq!(at.contacts().len(), 1);
        }
        self.log
            .borrow_mut()
            .push((self.name, at.step(), at.steps()));
        Ok(())
    }
}

fn steps_of(log: &[(&'static str, u64, u64)], name: &str) -> Vec<u64> {
    log.iter().filter(|e| e.0 == name).map(|e| e.1).collect()
}

#[test]
fn observers_fire_at_their_own_steps_in_order() {
    let mut w = pair_world();
    let log = RefCell::new(vec![]);
    let mk = |name, schedule, contacts| Logger {
        name,
        schedule,
        contacts,
        log: &log,
    };
    let mut a = mk("a", Schedule::every(3), false);
    let mut b = mk("b", Schedule::every(4).restarting_every(6), false);
    let mut c = mk("c", Schedule::every(5), true);
    let mut d = mk("d", Schedule::every(1), false);
    // contact forces are recorded only where `c` reads them
    w.set_record_contacts(false);
    let out = Driver::new()
        .observe(&mut a)
        .observe(&mut b)
        .observe(&mut c)
        .observe(&mut d)
        .run(&mut w, Some(12))
        .unwrap();
    assert_eq!(
        out,
        Outcome {
            steps: 12,
            stopped: false
        }
    );
    assert_eq!(w.steps(), 12);
    assert!(!w.records_contacts(), "the setting is restored");
    let log = log.into_inner();
    assert_eq!(steps_of(&log, "a"), [0, 3, 6, 9, 12]);
    // every 4 steps, counted again from every multiple of 6
    assert_eq!(steps_of(&log, "b"), [0, 4, 6, 10, 12]);
    assert_eq!(steps_of(&log, "c"), [0, 5, 10]);
    assert_eq!(steps_of(&log, "d"), (0..=12).collect::<Vec<_>>());
    // step 0 is the state before the first step; run and world steps agree
    // for a fresh world
    assert!(log.iter().all(|e| e.1 == e.2));
    // within a step, observers fire in the order they were added
    let at12: Vec<&str> = log.iter().filter(|e| e.1 == 12).map(|e| e.0).collect();
    assert_eq!(at12, ["a", "b", "d"]);

    // a second run counts its steps from 0 again; the world's steps go on
    let log2 = RefCell::new(vec![]);
    let mut e = Logger {
        name: "e",
        schedule: Schedule::every(2),
        contacts: false,
        log: &log2,
    };
    Driver::new().observe(&mut e).run(&mut w, Some(4)).unwrap();
    let log2 = log2.into_inner();
    assert_eq!(steps_of(&log2, "e"), [0, 2, 4]);
    assert_eq!(log2.iter().map(|e| e.2).collect::<Vec<_>>(), [12, 14, 16]);
}

#[test]
fn stop_condition_is_checked_at_its_multiples_after_step_0() {
    let mut w = pair_world();
    let out = Driver::new()
        .stop_when(4, |w: &World<Dim3>| w.steps() >= 6)
        .run(&mut w, None)
        .unwrap();
    assert_eq!(
        out,
        Outcome {
            steps: 8,
            stopped: true
        }
    );
    // never at step 0: a run makes at least one interval
    let out = Driver::new()
        .stop_when(1, |_: &World<Dim3>| true)
        .run(&mut w, None)
        .unwrap();
    assert_eq!(out.steps, 1);
    // the step count ends a run whose condition does not hold
    let out = Driver::new()
        .stop_when(2, |_: &World<Dim3>| false)
        .run(&mut w, Some(5))
        .unwrap();
    assert_eq!(
        out,
        Outcome {
            steps: 5,
            stopped: false
        }
    );
    assert!(Driver::<Dim3>::new().run(&mut w, None).is_err());
}

#[test]
fn run_plan_writes_frames_from_step_0_and_contacts_at_their_interval() {
    let mut w = pair_world();
    let mut sink = MemorySink::default();
    let plan = RunPlan {
        duration: 20e-5,
        frames_every: Some(5e-5),
        contacts_every: Some(10e-5),
    };
    let stats = dem::driver::run(&mut w, &plan, &mut sink, &mut |_| {}).unwrap();
    assert_eq!(
        (stats.steps, stats.frames, stats.contact_snapshots),
        (20, 5, 3)
    );
    let times: Vec<f64> = sink.frames.iter().map(|f| f.0).collect();
    assert_eq!(times[0], 0.0);
    assert!((times[4] - 20e-5).abs() < 1e-15);
    assert!(sink.contacts.iter().all(|c| c.1.len() == 1));
    assert!(w.records_contacts());
}

/// Per-step contact state of particle 0 (from `contact_counts`, the last
/// evaluation only).
struct EveryStep {
    in_contact: Vec<bool>,
}

impl Observer<Dim3> for EveryStep {
    fn schedule(&self) -> Schedule {
        Schedule::every(1)
    }
    fn observe(&mut self, at: &mut Sample<'_, Dim3>) -> Result<(), SinkError> {
        self.in_contact.push(at.contact_counts()[0] > 0);
        Ok(())
    }
}

/// Reads and clears the touched flags every `every` steps.
struct Touched {
    every: u64,
    /// (run step, touched since the last sample, in contact at the sample)
    samples: Vec<(u64, bool, bool)>,
}

impl Observer<Dim3> for Touched {
    fn schedule(&self) -> Schedule {
        Schedule::every(self.every)
    }
    fn observe(&mut self, at: &mut Sample<'_, Dim3>) -> Result<(), SinkError> {
        let now = at.contact_counts()[0] > 0;
        let t = at.take_touched()[0];
        assert!(!at.touched()[0], "take_touched clears");
        self.samples.push((at.step(), t, now));
        Ok(())
    }
}

#[test]
fn touched_flag_catches_every_bounce_between_samples() {
    // a sphere bouncing on a plane (e = 0.9): each contact lasts about 20
    // steps, flights last 200–600 steps, samples are 100 steps apart
    let r = 0.01;
    let m = 1000.0 * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    let kn = 1e3;
    let t_contact = std::f64::consts::PI / (kn / m).sqrt();
    let cfg = WorldConfig::<Dim3> {
        dt: t_contact / 20.0,
        gravity: Vector3::new(0.0, 0.0, -9.81),
        ..Default::default()
    };
    let mut w = World::new(cfg, table(kn, 0.9), vec![mat(), mat()]);
    w.add_wall(
        Box::new(Plane::new(Vector3::zeros(), Vector3::new(0.0, 0.0, 1.0))),
        1,
    );
    w.add_particle(particle(0, [0.0, 0.0, r + 0.05], [0.0; 3], r));
    let mut each = EveryStep { in_contact: vec![] };
    let mut touched = Touched {
        every: 100,
        samples: vec![],
    };
    Driver::new()
        .observe(&mut each)
        .observe(&mut touched)
        .run(&mut w, Some(3000))
        .unwrap();
    let c = &each.in_contact;
    // bounces: runs of contact steps
    let starts: Vec<usize> = (1..c.len()).filter(|&s| c[s] && !c[s - 1]).collect();
    assert!(starts.len() >= 5, "{} bounces", starts.len());
    for &s0 in &starts {
        let len = c[s0..].iter().take_while(|&&x| x).count();
        assert!((15..=25).contains(&len), "contact of {len} steps");
    }
    // the flag at a sample is exactly "some evaluation since the previous
    // sample had a contact", and the observer clears it
    let mut prev: Option<u64> = None;
    let mut missed_by_sampling = 0;
    for &(s, t, now) in &touched.samples {
        let lo = prev.map_or(0, |p| p + 1) as usize;
        let expect = c[lo..=s as usize].iter().any(|&x| x);
        assert_eq!(t, expect, "sample at step {s}");
        if t && !now {
            missed_by_sampling += 1;
        }
        prev = Some(s);
    }
    // every bounce is flagged at the sample that ends its window
    for &s0 in &starts {
        let k = s0.div_ceil(100);
        assert!(touched.samples[k].1, "bounce at step {s0}");
    }
    assert!(
        2 * missed_by_sampling >= starts.len(),
        "most bounces begin and end between two samples ({missed_by_sampling} of {})",
        starts.len()
    );
}

/// OR of the per-step contacts of every particle since the last sample,
/// compared with the touched flags at each sample.
struct Compare {
    every: u64,
    acc: Vec<bool>,
    samples: u64,
    flagged: usize,
}

impl Observer<Dim3> for Compare {
    fn schedule(&self) -> Schedule {
        Schedule::every(1)
    }
    fn observe(&mut self, at: &mut Sample<'_, Dim3>) -> Result<(), SinkError> {
        for (a, c) in self.acc.iter_mut().zip(at.contact_counts()) {
            *a |= c > 0;
        }
        if at.step() % self.every == 0 {
            let t = at.take_touched();
            assert_eq!(t, self.acc, "step {}", at.step());
            self.flagged += t.iter().filter(|&&x| x).count();
            self.acc.iter_mut().for_each(|a| *a = false);
            self.samples += 1;
        }
        Ok(())
    }
}

#[test]
fn touched_flags_follow_particles_across_blocks_rebuilds_and_resorts() {
    // 3,000 colliding spheres in a box on 2 threads: two blocks of the
    // parallel pair pass (block-crossing pairs), a list rebuild and re-sort
    // every few steps, walls on every side
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    pool.install(|| {
        let cfg = WorldConfig::<Dim3> {
            dt: 1e-5,
            ..Default::default()
        };
        let mut w = World::new(cfg, table(1e3, 0.7), vec![mat(), mat()]);
        let l = 0.04;
        for (pt, nrm) in [
            ([0.0; 3], [1.0, 0.0, 0.0]),
            ([0.0; 3], [0.0, 1.0, 0.0]),
            ([0.0; 3], [0.0, 0.0, 1.0]),
            ([l; 3], [-1.0, 0.0, 0.0]),
            ([l; 3], [0.0, -1.0, 0.0]),
            ([l; 3], [0.0, 0.0, -1.0]),
        ] {
            w.add_wall(
                Box::new(Plane::new(Dim3::vec_from3(pt), Dim3::vec_from3(nrm))),
                1,
            );
        }
        let mut rng = dem::rng::Rng::new(7);
        let pos = random_insertion(
            &Region::Box {
                lo: [0.0; 3],
                hi: [l; 3],
            },
            &SizeDistribution::Mono { radius: 0.001 },
            3000,
            3,
            &mut rng,
            100_000,
        );
        assert_eq!(pos.len(), 3000);
        for (k, (x, r)) in pos.into_iter().enumerate() {
            let v = [rng.normal(), rng.normal(), rng.normal()].map(|c| 0.5 * c);
            w.add_particle(particle(k as u64, x, v, r));
        }
        let mut cmp = Compare {
            every: 25,
            acc: vec![false; w.len()],
            samples: 0,
            flagged: 0,
        };
        Driver::new()
            .observe(&mut cmp)
            .run(&mut w, Some(500))
            .unwrap();
        assert_eq!(cmp.samples, 21);
        assert!(w.rebuilds() > 10, "{} rebuilds", w.rebuilds());
        assert!(w.list_stats().1 > 0.0, "no block-crossing pairs");
        assert!(cmp.flagged > 1000, "{} flags", cmp.flagged);
    });
}

fn settling_world() -> World<Dim3> {
    let cfg = WorldConfig::<Dim3> {
        dt: 2e-5,
        gravity: Vector3::new(0.0, 0.0, -9.81),
        ..Default::default()
    };
    let mut w = World::new(cfg, table(5e3, 0.3), vec![mat(), mat()]);
    let l = 0.02;
    for (pt, nrm) in [
        ([0.0; 3], [1.0, 0.0, 0.0]),
        ([0.0; 3], [0.0, 1.0, 0.0]),
        ([0.0; 3], [0.0, 0.0, 1.0]),
        ([l; 3], [-1.0, 0.0, 0.0]),
        ([l; 3], [0.0, -1.0, 0.0]),
    ] {
        w.add_wall(
            Box::new(Plane::new(Dim3::vec_from3(pt), Dim3::vec_from3(nrm))),
            1,
        );
    }
    let mut rng = dem::rng::Rng::new(3);
    let pos = random_insertion(
        &Region::Box {
            lo: [0.0; 3],
            hi: [l, l, 0.03],
        },
        &SizeDistribution::kiln(0.0012, 0.04, 1.4),
        80,
        3,
        &mut rng,
        100_000,
    );
    for (k, (x, r)) in pos.into_iter().enumerate() {
        w.add_particle(particle(k as u64, x, [0.0; 3], r));
    }
    w
}

/// The settling loop as it was before the driver (`World::step` now moves
/// the walls itself, which the loop did with `advance_walls`).
fn settle_by_hand(w: &mut World<Dim3>, s: &Settle) -> (f64, bool) {
    let t0 = w.time();
    loop {
        for _ in 0..s.check_every {
            w.step().unwrap();
        }
        let n = w.len().max(1) as f64;
        if w.kinetic_energy() < s.ke_per_particle * n && w.max_speed() < s.max_speed {
            return (w.time() - t0, true);
        }
        if w.time() - t0 >= s.max_time {
            return (w.time() - t0, false);
        }
    }
}

#[test]
fn settle_through_the_driver_equals_the_former_loop() {
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * 0.0012f64.powi(3);
    for (ke, max_time) in [(1e-4, 3.0), (1e-12, 0.05)] {
        let crit = Settle {
            ke_per_particle: ke * m * 9.81 * 0.0012,
            max_speed: 1e-2 * (9.81f64 * 0.0012).sqrt(),
            check_every: 500,
            max_time,
        };
        let mut a = settling_world();
        let mut b = settling_world();
        let got = dem::packing::settle(&mut a, &crit).unwrap();
        let want = settle_by_hand(&mut b, &crit);
        assert_eq!(got, want);
        assert_eq!(got.1, max_time > 1.0, "{got:?}");
        assert_eq!(a.steps(), b.steps());
        assert_eq!(a.state_bytes(), b.state_bytes());
    }
}

/// Particles added to a running world (the stirrer's rain in batches) join
/// the next list build, and the pairs already in contact keep their
/// tangential springs: the run is bitwise the one in which the newcomers
/// were there, untouched, from the start. (Adding particles after a list
/// build used to index past the old list's rows.)
#[test]
fn particles_added_mid_run_keep_the_old_contacts_springs() {
    // a sliding, spinning pair (a loaded tangential spring) and, far away,
    // newcomers at rest
    let slide = |w: &mut World<Dim3>| {
        w.add_particle(particle(0, [0.0; 3], [0.0, 0.01, 0.0], 0.01));
        w.add_particle(particle(1, [0.0199, 0.0, 0.0], [0.0, -0.01, 0.0], 0.01));
    };
    let newcomers: Vec<ParticleInit<Dim3>> = (0..3)
        .map(|k| particle(2 + k, [1.0 + 0.1 * k as f64, 0.0, 0.0], [0.0; 3], 0.01))
        .collect();
    let cfg = WorldConfig::<Dim3> {
        dt: 1e-5,
        ..Default::default()
    };
    let mut late = World::new(cfg.clone(), table(1e3, 0.5), vec![mat(), mat()]);
    slide(&mut late);
    late.set_record_contacts(true);
    Driver::new().run(&mut late, Some(200)).unwrap();
    let spring = late.contacts()[0].ft;
    assert!(
        Vector3::from(spring).norm() > 0.0,
        "the pair's spring is loaded before the newcomers arrive"
    );
    for p in newcomers.iter().cloned() {
        late.add_particle(p);
    }
    Driver::new().run(&mut late, Some(300)).unwrap();
    let mut early = World::new(cfg, table(1e3, 0.5), vec![mat(), mat()]);
    slide(&mut early);
    for p in newcomers {
        early.add_particle(p);
    }
    Driver::new().run(&mut early, Some(500)).unwrap();
    assert_eq!(late.len(), 5);
    let (a, b) = (late.particles(), early.particles());
    for (p, q) in a.iter().zip(&b) {
        assert_eq!(
            (p.position, p.velocity, p.omega),
            (q.position, q.velocity, q.omega),
            "particle {}",
            p.id
        );
    }
}
