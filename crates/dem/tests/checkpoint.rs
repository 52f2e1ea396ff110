//! Checkpoints: a world saved and restored at every step of a run in a
//! rotating drum (list rebuilds, re-sorts, wall contacts, a change of the
//! walls' motion, contact recording on and off) goes on bitwise like the
//! uninterrupted run, in 2D and 3D and for 1 and 2 threads; a run resumed
//! through the driver from any of its checkpoints ends in the same state with
//! the same observer results; foreign or damaged checkpoints are refused.

use dem::checkpoint::{CheckpointError, Checkpointer, Decoder, Encoder};
use dem::contact::{Material, PairParams, PairTable, TangentialDamping};
use dem::driver::{Driver, Observer, Sample, Schedule};
use dem::math::{Dim, Dim2, Dim3, Vector};
use dem::packing::{Region, SizeDistribution, jittered_lattice};
use dem::sink::SinkError;
use dem::wall::{Cylinder, Plane, SurfaceMotion};
use dem::world::{ParticleInit, World, WorldConfig};

const R: f64 = 0.05;
const L: f64 = 0.04;

fn mat() -> Material {
    Material {
        density: 2500.0,
        youngs_modulus: 1e7,
        poisson_ratio: 0.3,
    }
}

/// A drum of radius R (3D: length L with end walls), rotating about x
/// (3D) or z (2D), filled with `n` particles on a jittered lattice.
fn drum<D: Dim>(n: usize) -> World<D> {
    let kn = 2e3;
    let mut t = PairTable::new(3);
    t.set(
        0,
        0,
        PairParams::linear(kn, 0.4 * kn, 0.6, 0.5, TangentialDamping::FromKt),
    );
    t.set(
        0,
        1,
        PairParams::linear(kn, 0.4 * kn, 0.6, 0.8, TangentialDamping::FromKt),
    );
    t.set(
        0,
        2,
        PairParams::linear(kn, 0.4 * kn, 0.6, 0.1, TangentialDamping::FromKt),
    );
    let down = if D::D == 3 {
        [0.0, 0.0, -9.81]
    } else {
        [0.0, -9.81, 0.0]
    };
    let cfg = WorldConfig::<D> {
        dt: 1.0,
        gravity: D::vec_from3(down),
        ..Default::default()
    };
    let mut w = World::new(cfg, t, vec![mat(); 3]);
    let axis = D::vec_from3([1.0, 0.0, 0.0]);
    let spin = if D::D == 3 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 0.0, 1.0]
    };
    w.add_wall(
        Box::new(Cylinder::<D>::new(D::V::zero(), axis, R).rotating(spin, 6.0)),
        1,
    );
    if D::D == 3 {
        w.add_wall(
            Box::new(Plane::<D>::new(D::vec_from3([-L / 2.0, 0.0, 0.0]), axis)),
            2,
        );
        w.add_wall(
            Box::new(Plane::<D>::new(
                D::vec_from3([L / 2.0, 0.0, 0.0]),
                axis * -1.0,
            )),
            2,
        );
    }
    let dist = SizeDistribution::kiln(if D::D == 3 { 0.0015 } else { 0.0008 }, 0.05, 1.4);
    let region = Region::Cylinder {
        center: [0.0; 3],
        axis: 0,
        radius: R,
        lo: if D::D == 3 {
            -L / 2.0
        } else {
            f64::NEG_INFINITY
        },
        hi: if D::D == 3 { L / 2.0 } else { f64::INFINITY },
        max_height: f64::INFINITY,
    };
    let mut rng = dem::rng::Rng::new(11);
    let rmax = dist.r_max();
    let sites = jittered_lattice(&region, &dist, n, D::D, 2.1 * rmax, 0.04 * rmax, &mut rng);
    assert!(sites.len() >= n / 2, "{} sites", sites.len());
    for (k, (x, r)) in sites.into_iter().enumerate() {
        let v = D::vec_from3([rng.normal(), rng.normal(), rng.normal()]) * 0.5;
        w.add_particle(ParticleInit {
            id: k as u64,
            position: D::vec_from3(x),
            velocity: v,
            omega: D::A::zero(),
            radius: r,
            species: 0,
            tag: (k % 3) as u32,
        });
    }
    let dt = w.critical_dt() / 20.0;
    w.set_dt(dt);
    w
}

/// Step `a` uninterrupted and `b` through a save/restore into a freshly
/// built world before every step; their full states must stay equal.
fn save_restore_every_step<D: Dim>(n: usize, steps: u64) {
    let mut a = drum::<D>(n);
    let mut b = drum::<D>(n);
    a.prepare().unwrap();
    b.prepare().unwrap();
    let rebuilds0 = a.rebuilds();
    let faster = SurfaceMotion::<D> {
        center: D::V::zero(),
        omega: D::angular_about(
            if D::D == 3 {
                [1.0, 0.0, 0.0]
            } else {
                [0.0, 0.0, 1.0]
            },
            -15.0,
        ),
        velocity: D::V::zero(),
    };
    for s in 0..steps {
        // the walls change motion part-way, and contacts are recorded now and then
        if s == steps / 2 {
            a.wall_mut(0).set_motion(faster);
            b.wall_mut(0).set_motion(faster);
        }
        let rec = s % 7 == 0;
        a.set_record_contacts(rec);
        let bytes = b.save_state();
        let mut c = drum::<D>(n);
        c.restore_state(&bytes).unwrap();
        assert_eq!(
            c.save_state(),
            bytes,
            "restore is not the identity at step {s}"
        );
        b = c;
        b.set_record_contacts(rec);
        a.step().unwrap();
        b.step().unwrap();
        assert_eq!(
            a.save_state(),
            b.save_state(),
            "states differ after step {s}"
        );
        if rec {
            let (ca, cb) = (a.contacts(), b.contacts());
            assert_eq!(format!("{ca:?}"), format!("{cb:?}"), "contacts at step {s}");
        }
    }
    // across rebuilds that re-sort and rebuilds that do not (which ones
    // do follows the checkpointed rebuild count)
    let every = a.cfg.resort_every as u64;
    assert!(every > 1);
    assert!(
        a.rebuilds() > rebuilds0 + every,
        "the run must cross list rebuilds and a re-sort ({} → {})",
        rebuilds0,
        a.rebuilds()
    );
    assert!(a.touching_pairs() > 0);
}

fn with_threads(t: usize, f: impl FnOnce() + Send) {
    rayon::ThreadPoolBuilder::new()
        .num_threads(t)
        .build()
        .unwrap()
        .install(f);
}

#[test]
fn save_and_restore_at_every_step_is_bitwise_invisible_3d() {
    for t in [1, 2] {
        with_threads(t, || save_restore_every_step::<Dim3>(2500, 240));
    }
}

#[test]
fn save_and_restore_at_every_step_is_bitwise_invisible_2d() {
    for t in [1, 2] {
        with_threads(t, || save_restore_every_step::<Dim2>(1500, 240));
    }
}

/// Sums the kinetic energy at its samples: an observer with state.
struct EnergySum {
    every: u64,
    sum: f64,
    samples: u64,
}

impl<D: Dim> Observer<D> for EnergySum {
    fn schedule(&self) -> Schedule {
        Schedule::every(self.every)
    }
    fn observe(&mut self, at: &mut Sample<'_, D>) -> Result<(), SinkError> {
        self.sum += at.kinetic_energy();
        self.samples += 1;
        Ok(())
    }
    fn checkpoint(&mut self) -> Result<Vec<u8>, SinkError> {
        let mut e = Encoder::new();
        e.f64(self.sum);
        e.u64(self.samples);
        Ok(e.bytes)
    }
}

impl EnergySum {
    fn restore(&mut self, b: &[u8]) {
        let mut d = Decoder::new(b);
        self.sum = d.f64("sum").unwrap();
        self.samples = d.u64("samples").unwrap();
        d.finish("energy sum").unwrap();
    }
}

/// Keeps every checkpoint in memory.
#[derive(Default)]
struct KeepAll {
    every: u64,
    saved: Vec<(u64, Vec<u8>, Vec<Vec<u8>>)>,
}

impl<D: Dim> Checkpointer<D> for KeepAll {
    fn due(&mut self, run_step: u64) -> bool {
        run_step.is_multiple_of(self.every)
    }
    fn save(&mut self, w: &World<D>, s: u64, obs: Vec<Vec<u8>>) -> Result<(), SinkError> {
        self.saved.push((s, w.save_state(), obs));
        Ok(())
    }
}

#[test]
fn a_run_resumed_from_any_checkpoint_ends_like_the_uninterrupted_one() {
    let steps = 300;
    let mut w = drum::<Dim3>(1200);
    let mut obs = EnergySum {
        every: 13,
        sum: 0.0,
        samples: 0,
    };
    // always due: one at each of the driver's polls (every 64 run steps)
    let mut ck = KeepAll {
        every: 1,
        ..Default::default()
    };
    Driver::new()
        .observe(&mut obs)
        .checkpoints(&mut ck)
        .run(&mut w, Some(steps))
        .unwrap();
    let end = w.save_state();
    let steps_saved: Vec<u64> = ck.saved.iter().map(|c| c.0).collect();
    assert_eq!(steps_saved, [0, 64, 128, 192, 256]);
    // taking checkpoints changed nothing: a run without them ends the same
    let mut plain = drum::<Dim3>(1200);
    let mut plain_obs = EnergySum {
        every: 13,
        sum: 0.0,
        samples: 0,
    };
    Driver::new()
        .observe(&mut plain_obs)
        .run(&mut plain, Some(steps))
        .unwrap();
    assert_eq!(plain.save_state(), end);
    assert_eq!(plain_obs.sum.to_bits(), obs.sum.to_bits());
    for (s, state, states) in &ck.saved {
        let mut r = drum::<Dim3>(1200);
        r.restore_state(state).unwrap();
        let mut o = EnergySum {
            every: 13,
            sum: f64::NAN,
            samples: 0,
        };
        o.restore(&states[0]);
        Driver::new()
            .observe(&mut o)
            .resume_after(*s)
            .run(&mut r, Some(steps))
            .unwrap();
        assert_eq!(r.save_state(), end, "resumed after step {s}");
        assert_eq!(o.sum.to_bits(), obs.sum.to_bits(), "resumed after step {s}");
        assert_eq!(o.samples, obs.samples);
    }
}

#[test]
fn foreign_or_damaged_checkpoints_are_refused() {
    let w3 = drum::<Dim3>(300);
    let bytes = w3.save_state();
    // another dimension
    let mut w2 = drum::<Dim2>(300);
    let e = w2.restore_state(&bytes).unwrap_err();
    assert!(e.to_string().contains("3D world"), "{e}");
    // other walls (2D drum has one wall, 3D three)
    let mut w3b = drum::<Dim3>(300);
    w3b.add_wall(
        Box::new(Plane::<Dim3>::new(
            Dim3::vec_from3([0.0; 3]),
            Dim3::vec_from3([0.0, 0.0, 1.0]),
        )),
        2,
    );
    let e = w3b.restore_state(&bytes).unwrap_err();
    assert!(e.to_string().contains("walls"), "{e}");
    // truncated anywhere
    let mut fresh = drum::<Dim3>(300);
    for cut in [0, 5, 20, bytes.len() / 3, bytes.len() - 1] {
        let e = fresh.restore_state(&bytes[..cut]).unwrap_err();
        assert!(
            matches!(
                e,
                CheckpointError::Truncated { .. } | CheckpointError::Magic { .. }
            ),
            "cut at {cut}: {e}"
        );
    }
    // trailing garbage, another format version, not a checkpoint at all
    let mut longer = bytes.clone();
    longer.push(0);
    assert!(fresh.restore_state(&longer).is_err());
    let mut version = bytes.clone();
    version["repro-world".len()] ^= 0x7f;
    let e = fresh.restore_state(&version).unwrap_err();
    assert!(matches!(e, CheckpointError::Version { .. }), "{e}");
    assert!(matches!(
        fresh.restore_state(b"PAR1 not a checkpoint").unwrap_err(),
        CheckpointError::Magic { .. }
    ));
    // a refused restore left the world as it was
    assert_eq!(fresh.save_state(), drum::<Dim3>(300).save_state());
}
