//! Tables of the report, rendered as HTML and as Markdown.

#[derive(Clone, Debug, PartialEq)]
pub struct ReportTable {
    /// HTML anchor.
    pub id: String,
    pub caption: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
    /// A line under the table (e.g. the agreement count).
    pub note: Option<String>,
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn md_escape(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

impl ReportTable {
    pub fn html(&self) -> String {
        let mut s = format!(
            "<table id=\"{}\">\n<caption>{}</caption>\n<thead><tr>",
            html_escape(&self.id),
            html_escape(&self.caption)
        );
        for h in &self.header {
            s += &format!("<th>{}</th>", html_escape(h));
        }
        s += "</tr></thead>\n<tbody>\n";
        for r in &self.rows {
            s += "<tr>";
            for c in r {
                s += &format!("<td>{}</td>", html_escape(c));
            }
            s += "</tr>\n";
        }
        s += "</tbody>\n</table>\n";
        if let Some(n) = &self.note {
            s += &format!("<p class=\"note\">{}</p>\n", html_escape(n));
        }
        s
    }

    pub fn markdown(&self) -> String {
        let mut s = format!("**{}**\n\n|", md_escape(&self.caption));
        for h in &self.header {
            s += &format!(" {} |", md_escape(h));
        }
        s += "\n|";
        for _ in &self.header {
            s += "---|";
        }
        s += "\n";
        for r in &self.rows {
            s += "|";
            for c in r {
                s += &format!(" {} |", md_escape(c));
            }
            s += "\n";
        }
        if let Some(n) = &self.note {
            s += &format!("\n{}\n", md_escape(n));
        }
        s
    }
}

/// `value ± stderr` with a precision that suits the error (two significant
/// digits of the error), or the value alone.
pub fn plus_minus(v: f64, err: f64) -> String {
    if !v.is_finite() {
        return "–".into();
    }
    if !err.is_finite() || err <= 0.0 {
        return sig(v, 3);
    }
    let digits = (-(err.log10().floor()) + 1.0).max(0.0) as usize;
    if v.abs() < 1e-2 && v != 0.0 {
        // scientific, the same exponent for both
        let e = v.abs().log10().floor() as i32;
        let scale = 10f64.powi(e);
        let d = (-((err / scale).log10().floor()) + 1.0).clamp(0.0, 6.0) as usize;
        return format!("({:.d$} ± {:.d$})e{e}", v / scale, err / scale);
    }
    format!("{v:.digits$} ± {err:.digits$}")
}

/// `v` with `n` significant digits (scientific below 1e-3).
pub fn sig(v: f64, n: usize) -> String {
    if !v.is_finite() {
        return "–".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    if v.abs() < 1e-3 || v.abs() >= 1e6 {
        return format!("{:.*e}", n.saturating_sub(1), v);
    }
    let digits = (n as i32 - 1 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> ReportTable {
        ReportTable {
            id: "regimes-3d".into(),
            caption: "Flow regimes, 3D <ours / paper>".into(),
            header: vec!["J".into(), "Fr = 0.25".into(), "Fr = 1.00".into()],
            rows: vec![
                vec!["30 %".into(), "rolling / rolling ✔".into(), "a|b".into()],
                vec!["40 %".into(), "–".into(), "x & y".into()],
            ],
            note: Some("agreement: 1 of 1 cells run".into()),
        }
    }

    #[test]
    fn html_table_golden() {
        let want = "<table id=\"regimes-3d\">\n\
<caption>Flow regimes, 3D &lt;ours / paper&gt;</caption>\n\
<thead><tr><th>J</th><th>Fr = 0.25</th><th>Fr = 1.00</th></tr></thead>\n\
<tbody>\n\
<tr><td>30 %</td><td>rolling / rolling ✔</td><td>a|b</td></tr>\n\
<tr><td>40 %</td><td>–</td><td>x &amp; y</td></tr>\n\
</tbody>\n\
</table>\n\
<p class=\"note\">agreement: 1 of 1 cells run</p>\n";
        assert_eq!(sample().html(), want);
    }

    #[test]
    fn markdown_table_golden() {
        let want = "**Flow regimes, 3D <ours / paper>**\n\n\
| J | Fr = 0.25 | Fr = 1.00 |\n\
|---|---|---|\n\
| 30 % | rolling / rolling ✔ | a\\|b |\n\
| 40 % | – | x & y |\n\
\n\
agreement: 1 of 1 cells run\n";
        assert_eq!(sample().markdown(), want);
    }

    #[test]
    fn numbers_are_rounded_to_their_error() {
        assert_eq!(plus_minus(0.7634, 0.0123), "0.763 ± 0.012");
        assert_eq!(plus_minus(1.4, 0.3), "1.40 ± 0.30");
        assert_eq!(plus_minus(0.00142, 0.00011), "(1.42 ± 0.11)e-3");
        assert_eq!(plus_minus(f64::NAN, 0.1), "–");
        assert_eq!(plus_minus(2.5, f64::NAN), "2.50");
        assert_eq!(sig(0.000123, 2), "1.2e-4");
        assert_eq!(sig(12.345, 3), "12.3");
    }
}
