//! Progress display: an indicatif bar on a terminal, plain log lines otherwise.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;

pub struct Progress {
    bar: Option<ProgressBar>,
    label: String,
    last_decile: std::cell::Cell<i64>,
}

pub fn bar(label: &str) -> Progress {
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = ProgressBar::new(1000);
        b.set_style(
            ProgressStyle::with_template("{msg} [{bar:40}] {percent:>3}% eta {eta}")
                .expect("template")
                .progress_chars("=> "),
        );
        b.set_message(label.to_string());
        b
    });
    Progress {
        bar,
        label: label.to_string(),
        last_decile: std::cell::Cell::new(-1),
    }
}

impl Progress {
    pub fn set_fraction(&self, f: f64) {
        match &self.bar {
            Some(b) => b.set_position((f * 1000.0) as u64),
            None => {
                // quiet logs: one line per 10 %
                let d = (f * 10.0).floor() as i64;
                if d > self.last_decile.get() {
                    self.last_decile.set(d);
                    eprintln!("{}: {}%", self.label, d * 10);
                }
            }
        }
    }
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
