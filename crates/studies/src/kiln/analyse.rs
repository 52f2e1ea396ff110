//! The kiln's analyse stage: ⟨c⟩(n), M(n), D, S, the flow regime and the
//! velocity field of one run, from its frames and recorded setup.

use super::KilnParams;
use analysis::mixing::{
    Grid1, Grid2, Shape, cell_count, concentration_profile, diffusion_eq7_free_origin,
    diffusion_linear, entropy_mixing_index, mean_concentration, mixing_speed_from, theory_profile,
};
use contract::kiln::{FIT, frame_stats, profiles, series, setup, velocity_field};
use pipeline::{Scope, Stage, StageContext, StageError};
use store::frames::frame;
use store::{Cell, TableWriter, read_table};

pub struct Analyse;

/// Random recolourings averaged for M_random.
const RANDOM_COLOURINGS: usize = 4;

/// Flow regime from the time-averaged fraction of particles in a cataract
/// (flying across the drum, see `simulate`) and the fraction co-rotating with
/// the drum (spec A.5, CHOICE thresholds): centrifuging if ≥ 90 % co-rotate;
/// else rolling below 0.3 % in flight, rolling/cataracting up to 1 %,
/// cataracting above.
///
/// Decision: the spec's "airborne" (no contacts) counts the hops of a few r̄
/// on the surface of a rolling bed as well; measured that way the rolling 2D
/// bed at Fr = 0.25 (a flat surface in its velocity field) had 2–3 %
/// airborne and came out "cataracting". A flight of R/2 is what tells a
/// cataract from an avalanche, so the classifier counts only those; the
/// short-hop fraction is still reported as `airborne_fraction`.
pub fn classify(
    airborne: f64,
    corotating: f64,
    t_rolling: f64,
    t_cataracting: f64,
    t_centrifuging: f64,
) -> &'static str {
    if corotating >= t_centrifuging {
        "centrifuging"
    } else if airborne < t_rolling {
        "rolling"
    } else if airborne < t_cataracting {
        "rolling/cataracting"
    } else {
        "cataracting"
    }
}

/// The derived quantities of a run as simulate recorded them (`setup.parquet`).
struct Recorded {
    grid_cells: usize,
    m_random: f64,
    dim: usize,
    r_mean: f64,
    big_r: f64,
    length: f64,
    omega: f64,
}

fn recorded(ctx: &StageContext, p: &KilnParams) -> Result<Recorded, StageError> {
    let t = read_table(&input(ctx, setup::TABLE.file)?.path)?;
    let one = |c: store::Column| {
        t.f64(c.name)
            .and_then(|v| v.first().copied())
            .ok_or_else(|| StageError::Failed(format!("{}: no {}", setup::TABLE.file, c.name)))
    };
    Ok(Recorded {
        grid_cells: one(setup::GRID_CELLS)? as usize,
        m_random: one(setup::M_RANDOM)?,
        dim: p.dim as usize,
        r_mean: one(setup::R_MEAN)?,
        big_r: one(setup::R)?,
        length: one(setup::L)?,
        omega: one(setup::OMEGA)?,
    })
}

fn input<'a>(ctx: &'a StageContext, name: &str) -> Result<&'a pipeline::Input, StageError> {
    ctx.inputs
        .iter()
        .find(|i| i.name == name)
        .ok_or_else(|| StageError::Failed(format!("no input {name}")))
}

impl Stage for Analyse {
    fn kind(&self) -> &'static str {
        "rotary_kiln.analyse"
    }
    fn code(&self) -> pipeline::Code {
        crate::stage_code(
            &["kiln/analyse.rs"],
            &[crate::crate_code!(analysis), crate::crate_code!(store)],
            &[
                &setup::TABLE,
                &frame_stats::TABLE,
                &series::TABLE,
                &profiles::TABLE,
                &velocity_field::TABLE,
                &FIT,
            ],
        )
    }
    fn scope(&self) -> Scope {
        Scope::PerPoint
    }
    fn after(&self) -> &'static [&'static str] {
        &["simulate"]
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
        let p = &KilnParams::read(ctx.params)?;
        let s = recorded(ctx, p)?;
        let frames = read_table(&input(ctx, store::frames::FRAMES_FILE)?.path)?;
        let stats = read_table(&input(ctx, frame_stats::TABLE.file)?.path)?;
        let col = |t: &store::Table, c: &str| {
            t.f64(c)
                .ok_or_else(|| StageError::Failed(format!("missing column {c}")))
        };
        let (n_col, x, y, z, vy, vz, r, tag) = (
            col(&frames, frame::TIME.name)?,
            col(&frames, frame::X.name)?,
            col(&frames, frame::Y.name)?,
            col(&frames, frame::Z.name)?,
            col(&frames, frame::VY.name)?,
            col(&frames, frame::VZ.name)?,
            col(&frames, frame::RADIUS.name)?,
            col(&frames, frame::TAG.name)?,
        );
        let np = frames.rows() / (stats.rows().max(1));
        let nframes = stats.rows();
        let shape = if s.dim == 3 {
            Shape::Sphere
        } else {
            Shape::Disk
        };
        let cell = p.cell_over_r * s.r_mean;
        let nl = cell_count(s.length, cell);
        let slices = Grid1 {
            x0: -s.length / 2.0,
            dx: s.length / nl as f64,
            n: nl,
        };
        // M(n) on the grid simulate chose on the settled bed (spec A.7); the
        // velocity field on the fine cells of `cell_over_r`·r̄
        let square = |nt: usize| {
            let g1 = Grid1 {
                x0: -s.big_r,
                dx: 2.0 * s.big_r / nt as f64,
                n: nt,
            };
            Grid2 { a: g1, b: g1 }
        };
        let grid = square(s.grid_cells);
        let vgrid = square(cell_count(2.0 * s.big_r, cell));
        let (mut ns, mut cs, mut ms, mut mns, mut cor) = (vec![], vec![], vec![], vec![], vec![]);
        let mut profiles: Vec<Vec<f64>> = vec![];
        // velocity field: sums over frames after the first revolution, per grid cell
        let mut vfield = vec![(0.0f64, 0.0f64, 0u64); vgrid.a.n * vgrid.b.n];
        // slip: mean orbital rate of the wall layer (within slip_layer_over_r·r̄
        // of the mantle) over frames after the first revolution
        let layer = s.big_r - p.slip_layer_over_r * s.r_mean;
        let (mut orbit_sum, mut orbit_n) = (0.0, 0usize);
        let air = col(&stats, frame_stats::AIRBORNE_FRACTION.name)?;
        let cat = col(&stats, frame_stats::CATARACT_FRACTION.name)?;
        let mut w = TableWriter::create(
            &ctx.out_dir.join(series::TABLE.file),
            series::TABLE.schema(),
            &[],
        )?;
        for f in 0..nframes {
            let rg = f * np..(f + 1) * np;
            let n = n_col[rg.start];
            let red: Vec<bool> = tag[rg.clone()]
                .iter()
                .map(|t| (*t as u32) & 1 != 0)
                .collect();
            let black: Vec<bool> = tag[rg.clone()]
                .iter()
                .map(|t| (*t as u32) & 2 != 0)
                .collect();
            let mc = if s.dim == 3 {
                let prof = concentration_profile(
                    &x[rg.clone()],
                    &r[rg.clone()],
                    &red,
                    &slices,
                    Shape::Sphere,
                );
                let mc = mean_concentration(&prof, &slices, s.length);
                profiles.push(prof);
                mc
            } else {
                f64::NAN
            };
            if n >= 1.0 {
                for k in rg.clone() {
                    let rho2 = y[k] * y[k] + z[k] * z[k];
                    if rho2 > layer * layer {
                        orbit_sum += (y[k] * vz[k] - z[k] * vy[k]) / rho2;
                        orbit_n += 1;
                    }
                    let (i, j) = (vgrid.a.cell_of(y[k]), vgrid.b.cell_of(z[k]));
                    if let (Some(i), Some(j)) = (i, j) {
                        let c = &mut vfield[i * vgrid.b.n + j];
                        c.0 += vy[k];
                        c.1 += vz[k];
                        c.2 += 1;
                    }
                }
            }
            let m = entropy_mixing_index(
                &y[rg.clone()],
                &z[rg.clone()],
                &r[rg.clone()],
                &black,
                &grid,
                shape,
            );
            // the same positions coloured at random (same black fraction by count,
            // seeded by the frame): the largest M this grid can show for them.
            // M/M_random is reported beside M (CHOICE, not in the paper): with
            // ~1.5 particles per cell (2D) M itself cannot approach 1.
            let p_black = black.iter().filter(|b| **b).count() as f64 / np.max(1) as f64;
            let mut rng = dem::rng::Rng::new(0x6b69_6c6e ^ f as u64);
            let mut m_rand = 0.0;
            for _ in 0..RANDOM_COLOURINGS {
                let shuffled: Vec<bool> = (0..np).map(|_| rng.uniform() < p_black).collect();
                m_rand += entropy_mixing_index(
                    &y[rg.clone()],
                    &z[rg.clone()],
                    &r[rg.clone()],
                    &shuffled,
                    &grid,
                    shape,
                );
            }
            let m_norm = m / (m_rand / RANDOM_COLOURINGS as f64);
            // co-rotating: orbital rate about the axis within 10 % of Ω
            let co = rg
                .clone()
                .filter(|&k| {
                    let rho2 = y[k] * y[k] + z[k] * z[k];
                    rho2 > 0.0 && ((y[k] * vz[k] - z[k] * vy[k]) / rho2 / s.omega - 1.0).abs() < 0.1
                })
                .count() as f64
                / np as f64;
            w.push(&[
                Cell::F64(n),
                Cell::F64(mc),
                Cell::F64(m),
                Cell::F64(m_norm),
                Cell::F64(air[f]),
                Cell::F64(cat[f]),
                Cell::F64(co),
            ])?;
            ns.push(n);
            cs.push(mc);
            ms.push(m);
            mns.push(m_norm);
            cor.push(co);
        }
        w.finish()?;
        let revs = p.revolutions;
        let fail = |e: analysis::FitError| StageError::Failed(e.to_string());
        // D in m² per revolution; linear fit over n ∈ [1, revs] (spec CHOICE), eq (7) over all n
        let (d_lin, d_lin_err, lf, d7, d7_n0) = if s.dim == 3 {
            let sel: Vec<usize> = (0..ns.len()).filter(|&k| ns[k] >= 1.0).collect();
            let (a, b): (Vec<f64>, Vec<f64>) = sel.iter().map(|&k| (ns[k], cs[k])).unzip();
            let (d, de, lf) = diffusion_linear(&a, &b, s.length).map_err(fail)?;
            // eq. (7) for n ≥ 1 with a free time origin n₀ ∈ [−1, 1] rev (spec
            // A.5; CHOICE window), not pinned at ¼ at n = 0
            let (d7, n0) = diffusion_eq7_free_origin(
                &ns,
                &cs,
                s.length,
                s.length * s.length,
                1.0,
                (-1.0, 1.0),
            )
            .map_err(fail)?;
            (d, de, lf.r2, d7.value, n0)
        } else {
            (f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN)
        };
        // profiles at a quarter, half, three quarters and the end of the run
        // against eq. (5) with the eq. (7) D (the paper's Fig. 6 uses n = 10…40)
        let mut pw = TableWriter::create(
            &ctx.out_dir.join(profiles::TABLE.file),
            profiles::TABLE.schema(),
            &[],
        )?;
        let (mut sq, mut cnt) = (0.0, 0usize);
        if s.dim == 3 {
            for q in 1..=4 {
                let target = revs * q as f64 / 4.0;
                let Some(f) = (0..ns.len())
                    .min_by(|&a, &b| (ns[a] - target).abs().total_cmp(&(ns[b] - target).abs()))
                else {
                    continue;
                };
                for (k, c) in profiles[f].iter().enumerate() {
                    let xc = slices.centre(k);
                    let th = theory_profile(xc, ns[f], d7, s.length);
                    if c.is_finite() {
                        sq += (c - th) * (c - th);
                        cnt += 1;
                    }
                    pw.push(&[
                        Cell::F64(ns[f]),
                        Cell::F64(xc / s.length),
                        Cell::F64(*c),
                        Cell::F64(th),
                    ])?;
                }
            }
        }
        pw.finish()?;
        let profile_rms = if cnt > 0 {
            (sq / cnt as f64).sqrt()
        } else {
            f64::NAN
        };
        let mut vw = TableWriter::create(
            &ctx.out_dir.join(velocity_field::TABLE.file),
            velocity_field::TABLE.schema(),
            &[],
        )?;
        let wall = s.omega * s.big_r;
        for i in 0..vgrid.a.n {
            for j in 0..vgrid.b.n {
                let (sy, sz, m) = vfield[i * vgrid.b.n + j];
                if m > 0 {
                    vw.push(&[
                        Cell::F64(vgrid.a.centre(i) / s.big_r),
                        Cell::F64(vgrid.b.centre(j) / s.big_r),
                        Cell::F64(sy / m as f64 / wall),
                        Cell::F64(sz / m as f64 / wall),
                        Cell::U64(m),
                    ])?;
                }
            }
        }
        vw.finish()?;
        // M = 1 − (1 − M₀) e^(−S n) with the measured M₀ (spec A.7)
        let sf =
            mixing_speed_from(&ns, &ms, ms.first().copied().unwrap_or(0.0), 20.0).map_err(fail)?;
        let sfn = mixing_speed_from(&ns, &mns, mns.first().copied().unwrap_or(0.0), 20.0)
            .map_err(fail)?;
        let slip_ratio = if orbit_n > 0 {
            orbit_sum / orbit_n as f64 / s.omega
        } else {
            f64::NAN
        };
        // regime from the second half of the run
        let half: Vec<usize> = (0..ns.len()).filter(|&k| ns[k] >= revs / 2.0).collect();
        let mean = |v: &[f64]| half.iter().map(|&k| v[k]).sum::<f64>() / half.len().max(1) as f64;
        let (fa, fk, fc) = (mean(&air), mean(&cat), mean(&cor));
        let regime = classify(
            fk,
            fc,
            p.regime_rolling_below,
            p.regime_cataracting_above,
            p.regime_centrifuging_above,
        );
        let mut out = TableWriter::create(&ctx.out_dir.join(FIT.file), FIT.schema(), &[])?;
        let r2 = s.big_r * s.big_r;
        out.push(&[
            Cell::Str(ctx.task_id.to_string()),
            Cell::U64(s.dim as u64),
            Cell::F64(p.Fr),
            Cell::F64(p.J),
            Cell::F64(p.R_over_r),
            Cell::U64(np as u64),
            Cell::F64(revs),
            Cell::F64(d_lin / r2),
            Cell::F64(d_lin_err / r2),
            Cell::F64(d7 / r2),
            Cell::F64(d7 / (s.r_mean * s.r_mean)),
            Cell::F64(d7 * s.omega / (2.0 * std::f64::consts::PI)),
            Cell::F64(lf),
            Cell::F64(profile_rms),
            Cell::F64(sf.value),
            Cell::F64(sf.stderr),
            Cell::F64(sf.rms),
            Cell::F64(sfn.value),
            Cell::F64(sfn.stderr),
            Cell::F64(fa),
            Cell::F64(fk),
            Cell::F64(fc),
            Cell::Str(regime.to_string()),
            Cell::F64(p.L_over_R),
            Cell::U64(ctx.seed),
            Cell::F64(slip_ratio),
            Cell::F64(s.m_random),
            Cell::U64(s.grid_cells as u64),
            Cell::F64(sf.rms),
            Cell::F64(d7_n0),
        ])?;
        out.finish()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::classify;

    #[test]
    fn regime_thresholds() {
        assert_eq!(classify(0.001, 0.0, 0.003, 0.01, 0.9), "rolling");
        assert_eq!(
            classify(0.005, 0.0, 0.003, 0.01, 0.9),
            "rolling/cataracting"
        );
        assert_eq!(classify(0.05, 0.2, 0.003, 0.01, 0.9), "cataracting");
        assert_eq!(classify(0.0, 0.95, 0.003, 0.01, 0.9), "centrifuging");
    }
}
