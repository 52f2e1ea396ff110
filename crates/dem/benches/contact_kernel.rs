//! Regression guard for the hot paths: the contact kernel of both laws on a
//! batch of synthetic contacts, and one full step of a settled 2,000-sphere
//! bed. `cargo bench -p dem` (criterion); speed is never asserted in tests.

use criterion::{Criterion, criterion_group, criterion_main};
use dem::contact::{
    ContactInput, ContactOptions, Material, PairParams, TangentialDamping, contact_force,
};
use dem::math::Dim3;
use nalgebra::Vector3;
use std::hint::black_box;

fn contacts(n: usize) -> Vec<ContactInput<Dim3>> {
    let mut rng = dem::rng::Rng::new(1);
    (0..n)
        .map(|_| {
            let nv = Vector3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
            ContactInput {
                n: nv,
                delta: 1e-5 * (1.0 + rng.uniform()),
                vc: Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 0.1,
                mstar: 5e-6,
                rstar: 5e-4,
                slid: false,
            }
        })
        .collect()
}

fn kernel(c: &mut Criterion) {
    let cs = contacts(4096);
    let lin = PairParams::linear(1e3, 290.0, 0.71, 0.5, TangentialDamping::FromKt);
    let m = Material {
        density: 2500.0,
        youngs_modulus: 5e8,
        poisson_ratio: 0.3,
    };
    let hz = PairParams::hertz(&m, &m, 0.71, 0.5);
    let mut hist = vec![Vector3::zeros(); cs.len()];
    c.bench_function("contact_kernel/linear/4096", |b| {
        b.iter(|| {
            let mut s = Vector3::zeros();
            for (ci, h) in cs.iter().zip(hist.iter_mut()) {
                s += contact_force::<Dim3, false>(&lin, &ContactOptions::default(), 1e-5, ci, h)
                    .force;
            }
            black_box(s)
        })
    });
    c.bench_function("contact_kernel/hertz/4096", |b| {
        b.iter(|| {
            let mut s = Vector3::zeros();
            for (ci, h) in cs.iter().zip(hist.iter_mut()) {
                s +=
                    contact_force::<Dim3, true>(&hz, &ContactOptions::default(), 1e-5, ci, h).force;
            }
            black_box(s)
        })
    });
}

fn drum_step(c: &mut Criterion) {
    let drum = dem::reference::ReferenceDrum {
        particles: 2000,
        ..Default::default()
    };
    let mut w = drum
        .prepared(dem::reference::DrumModel::Hooke, 1, 3000, 2000)
        .expect("drum");
    w.set_record_contacts(false);
    c.bench_function("drum_step/hooke/2000", |b| b.iter(|| w.step().unwrap()));
}

criterion_group!(benches, kernel, drum_step);
criterion_main!(benches);
