//! The generated report end to end: the kiln smoke profile through
//! `repro run` (which renders the report as its last, cached step), every
//! kiln figure present as SVG and PNG, the profile marked as reduced, the
//! missing studies saying so in place, and the page opened in headless
//! Chromium: a screenshot that is not blank and no console errors.
//!
//! Chromium is Debian's `chromium`, installed by the test (tests/support) when missing and run as root. Without it this
//! test fails (it does not skip), unless REPRO_NO_BROWSER=1 is set.

mod support;

use std::path::{Path, PathBuf};
use std::process::Command;

fn repro(dir: &Path, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_repro"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

fn smoke_workspace(name: &str) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let d = std::env::temp_dir().join(format!("repro-report-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("experiments")).unwrap();
    for f in ["kiln.yaml", "walkers.yaml"] {
        std::fs::copy(
            root.join("experiments").join(f),
            d.join("experiments").join(f),
        )
        .unwrap();
    }
    std::fs::write(
        d.join("pipeline.yaml"),
        "experiments: [experiments/walkers.yaml, experiments/kiln.yaml]\nprofiles: [smoke, quick, paper]\ndefault_profile: smoke\nreport: report/\n",
    )
    .unwrap();
    d
}

/// Every figure of the kiln section (ids as the report names them).
const KILN_FIGURES: &[&str] = &[
    "kiln_fig4_velocity_3d",
    "kiln_fig4_velocity_2d",
    "kiln_fig5_mean_c",
    "kiln_fig6_profiles",
    "kiln_fig7_diffusion",
    "kiln_dstar_exponent",
    "kiln_fig8_mixing_index",
    "kiln_fig9_mixing_speed_3d",
    "kiln_fig10_mixing_speed_2d",
];

#[test]
fn the_report_renders_every_kiln_figure_from_a_smoke_run_and_is_cached() {
    let d = smoke_workspace("figures");
    let o = repro(&d, &["run"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("report ran:"), "{err}");
    let report = d.join("report");
    let html = std::fs::read_to_string(report.join("index.html")).unwrap();
    let md = std::fs::read_to_string(report.join("README.md")).unwrap();
    for id in KILN_FIGURES {
        for ext in ["svg", "png"] {
            let f = report.join("figures").join(format!("{id}.{ext}"));
            let len = std::fs::metadata(&f).map(|m| m.len()).unwrap_or(0);
            assert!(len > 2000, "{} missing or tiny ({len} bytes)", f.display());
        }
        assert!(
            html.contains(&format!("<figure id=\"{id}\">")),
            "{id} not inline"
        );
        assert!(
            md.contains(&format!("(figures/{id}.svg)")),
            "{id} not linked"
        );
    }
    // each figure names the paper figure it regenerates; the profile is marked
    assert!(html.contains("Regenerates Finnie et al. 2005, Fig. 7"));
    assert!(html.contains("Profile smoke: reduced sizes"));
    assert!(html.contains("NOT the paper's results"));
    assert!(!html.contains("Profile paper"));
    // tables in both renderings, with ours beside the paper's
    for t in [
        "kiln-regimes-3d",
        "kiln-regimes-2d",
        "kiln-fits",
        "kiln-dstar-exponent",
    ] {
        assert!(html.contains(&format!("<table id=\"{t}\">")), "{t}");
    }
    assert!(md.contains("Table 1: flow regimes, 3D — ours / paper"));
    assert!(md.contains("| reference: Dury & Ristow 1999 | 2 |"));
    // no kiln figure is reported missing; the studies not run are
    let kiln = &html[html.find("<section id=\"kiln\">").unwrap()..];
    let kiln = &kiln[..kiln.find("</section>").unwrap()];
    assert!(!kiln.contains("Not available"), "{kiln}");
    assert!(html.contains("<section id=\"stirrer\">"));
    assert!(html.matches("class=\"missing\"").count() >= 3);
    // self-contained: no external resources
    for external in [
        "src=\"http",
        "href=\"http",
        "<link ",
        "<script",
        "@import",
        "url(",
    ] {
        assert!(
            !html.contains(external),
            "the page loads something: {external}"
        );
    }
    // the second run: everything cached, the report too; a deleted figure is restored
    std::fs::remove_file(report.join("figures/kiln_fig7_diffusion.png")).unwrap();
    let o = repro(&d, &["run"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("report cached:"), "{err}");
    assert!(String::from_utf8_lossy(&o.stdout).contains("ran=0 "));
    assert!(report.join("figures/kiln_fig7_diffusion.png").is_file());
    // `repro report --open` prints the page's path
    let o = repro(&d, &["report", "--open"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.trim().ends_with("report/index.html"), "{out}");
    assert!(Path::new(out.trim()).is_file());

    browser_check(&report.join("index.html"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_report_without_results_says_what_is_missing() {
    let d = smoke_workspace("empty");
    let o = repro(&d, &["report"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(d.join("report/index.html")).unwrap();
    assert!(html.contains("Not available:</strong> every kiln figure and table"));
    assert!(html.contains("results/kiln/summary.parquet does not exist"));
    let _ = std::fs::remove_dir_all(&d);
}

/// Headless Chromium: (screenshot PNG bytes, stderr).
fn chromium(page: &Path, shot: &Path) -> Option<(Vec<u8>, String)> {
    if !support::chromium_available() {
        return None;
    }
    let profile = shot.with_extension("profile");
    let o = Command::new("chromium")
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            "--enable-logging=stderr",
            "--v=0",
            "--window-size=1280,2400",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--screenshot={}", shot.display()))
        .arg(format!("file://{}", page.display()))
        .output()
        .ok()?;
    let _ = std::fs::remove_dir_all(&profile);
    let png = std::fs::read(shot).ok()?;
    Some((png, String::from_utf8_lossy(&o.stderr).to_string()))
}

fn console_errors(stderr: &str) -> Vec<&str> {
    stderr
        .lines()
        .filter(|l| l.contains("CONSOLE") || l.contains("Uncaught"))
        .collect()
}

fn browser_check(page: &Path) {
    if std::env::var("REPRO_NO_BROWSER").as_deref() == Ok("1") {
        eprintln!("REPRO_NO_BROWSER=1: browser check skipped");
        return;
    }
    let dir = page.parent().unwrap();
    let Some((png, stderr)) = chromium(page, &dir.join("shot.png")) else {
        panic!(
            "headless chromium did not run: install Debian's `chromium` (the test does when run as root), or set REPRO_NO_BROWSER=1"
        );
    };
    let errors = console_errors(&stderr);
    assert!(errors.is_empty(), "console errors: {errors:?}");
    let img = image::load_from_memory(&png)
        .expect("a PNG screenshot")
        .to_rgb8();
    let (w, h) = img.dimensions();
    assert!(w >= 1000 && h >= 1000, "{w}x{h}");
    let non_white = img
        .pixels()
        .filter(|p| p.0.iter().any(|&c| c < 235))
        .count();
    let share = non_white as f64 / (w as f64 * h as f64);
    assert!(
        share > 0.02,
        "screenshot is blank ({:.3} % drawn)",
        100.0 * share
    );
    // colour, not just text: the figures' series are drawn
    let coloured = img
        .pixels()
        .filter(|p| {
            let [r, g, b] = p.0;
            r.max(g).max(b) - r.min(g).min(b) > 60
        })
        .count();
    assert!(
        coloured > 500,
        "no coloured pixels: the figures did not render ({coloured})"
    );

    // the console check itself can fail: a page that logs an error is caught
    let bad = dir.join("bad.html");
    std::fs::write(
        &bad,
        "<!DOCTYPE html><p>x</p><script>console.error('deliberate'); undefinedFunction();</script>",
    )
    .unwrap();
    let (_, stderr) = chromium(&bad, &dir.join("bad.png")).expect("chromium");
    assert!(
        !console_errors(&stderr).is_empty(),
        "console errors are not detected; stderr was:\n{stderr}"
    );
}
