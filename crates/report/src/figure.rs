//! Figures as data ([`Figure`] → panels → series, reference bands, arrows),
//! drawn with plotters to SVG (inline in the page) and PNG (embedded DejaVu
//! font, so no system fonts are needed).

use crate::ReportError;
use plotters::coord::Shift;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mark {
    Line,
    Dashed,
    Points,
    /// Markers joined by a thin line.
    LinePoints,
}

#[derive(Clone, Debug)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    /// Symmetric y error bars (empty: none).
    pub errors: Vec<f64>,
    pub mark: Mark,
    /// Paper or literature values: drawn in grey/black, labelled as reference.
    pub reference: bool,
}

impl Series {
    pub fn ours(label: impl Into<String>, points: Vec<(f64, f64)>, mark: Mark) -> Series {
        Series {
            label: label.into(),
            points,
            errors: vec![],
            mark,
            reference: false,
        }
    }
    pub fn reference(label: impl Into<String>, points: Vec<(f64, f64)>, mark: Mark) -> Series {
        Series {
            reference: true,
            ..Series::ours(label, points, mark)
        }
    }
    pub fn with_errors(mut self, errors: Vec<f64>) -> Series {
        self.errors = errors;
        self
    }
}

/// A shaded reference region (x range × y range).
#[derive(Clone, Debug)]
pub struct Band {
    pub label: String,
    pub x: (f64, f64),
    pub y: (f64, f64),
}

/// A vector field: (x, y, dx, dy) in data units, already scaled for display.
#[derive(Clone, Debug)]
pub struct Arrows {
    pub label: String,
    pub items: Vec<(f64, f64, f64, f64)>,
}

#[derive(Clone, Debug, Default)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_log: bool,
    pub y_log: bool,
    /// Axis ranges; `None`: from the data (with a margin).
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
    pub series: Vec<Series>,
    pub bands: Vec<Band>,
    pub arrows: Vec<Arrows>,
}

/// One figure of the report: which paper figure it regenerates, a caption and
/// one or more panels side by side.
#[derive(Clone, Debug)]
pub struct Figure {
    /// File stem under `figures/` and the HTML anchor.
    pub id: String,
    /// "Finnie et al. 2005, Fig. 7: D/R² vs Fr for J = 20, 30, 40 %".
    pub regenerates: String,
    pub caption: String,
    pub panels: Vec<Panel>,
}

/// Ours: a colour-blind-safe palette (Okabe–Ito); references are grey/black.
const PALETTE: [RGBColor; 6] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
];
const REFERENCE: [RGBColor; 4] = [
    RGBColor(0, 0, 0),
    RGBColor(120, 120, 120),
    RGBColor(60, 60, 60),
    RGBColor(170, 170, 170),
];
/// Dash and gap lengths of dashed series, by their rank among the panel's
/// references (or ours), so that lines of the same grey stay apart.
const DASHES: [(u32, u32); 4] = [(8, 5), (3, 3), (14, 4), (6, 2)];
const BAND: RGBColor = RGBColor(160, 160, 160);

const PANEL_W: u32 = 560;
const PANEL_H: u32 = 420;
const LEGEND_ROW: u32 = 22;

fn font_once() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // DejaVu Sans is embedded: the PNG needs no system font, the SVG names
        // `sans-serif` and the browser picks its own.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

impl Figure {
    fn legend_entries(&self) -> Vec<(String, Legend)> {
        let mut out = vec![];
        for p in &self.panels {
            for (s, (colour, _)) in p.series.iter().zip(styles(p)) {
                let e = (s.label.clone(), Legend::Series(s.mark, colour));
                if !out.iter().any(|(l, _)| *l == e.0) {
                    out.push(e);
                }
            }
            for b in &p.bands {
                if !out.iter().any(|(l, _)| *l == b.label) {
                    out.push((b.label.clone(), Legend::Band));
                }
            }
            for a in &p.arrows {
                if !out.iter().any(|(l, _)| *l == a.label) {
                    out.push((a.label.clone(), Legend::Arrow));
                }
            }
        }
        out
    }

    /// Legend rows (entries packed left to right, wrapping at the figure width).
    fn legend_rows(&self) -> Vec<Vec<(String, Legend)>> {
        let width = self.size().0 as usize;
        let mut rows: Vec<Vec<(String, Legend)>> = vec![];
        let mut used = 0;
        for e in self.legend_entries() {
            let w = legend_width(&e.0);
            if rows.is_empty() || used + w > width.saturating_sub(20) {
                rows.push(vec![]);
                used = 10;
            }
            used += w;
            rows.last_mut().unwrap().push(e);
        }
        rows
    }

    pub fn size(&self) -> (u32, u32) {
        let n = self.panels.len().max(1) as u32;
        (PANEL_W * n, PANEL_H)
    }

    fn full_size(&self) -> (u32, u32) {
        let (w, h) = self.size();
        (w, h + LEGEND_ROW * self.legend_rows().len() as u32 + 8)
    }

    /// The figure as an SVG document.
    pub fn svg(&self) -> Result<String, ReportError> {
        font_once();
        let mut out = String::new();
        {
            let root = SVGBackend::with_string(&mut out, self.full_size()).into_drawing_area();
            self.draw(&root)?;
            root.present().map_err(|e| self.err(e))?;
        }
        Ok(out)
    }

    /// The figure as a PNG file.
    pub fn png(&self, path: &Path) -> Result<(), ReportError> {
        font_once();
        let root = BitMapBackend::new(path, self.full_size()).into_drawing_area();
        self.draw(&root)?;
        root.present().map_err(|e| self.err(e))?;
        Ok(())
    }

    fn err(&self, e: impl std::fmt::Display) -> ReportError {
        ReportError::Plot {
            figure: self.id.clone(),
            message: e.to_string(),
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        root.fill(&WHITE).map_err(|e| self.err(e))?;
        let (_, h) = self.size();
        let (plots, legend) = root.split_vertically(h);
        let panels = plots.split_evenly((1, self.panels.len().max(1)));
        for (p, area) in self.panels.iter().zip(&panels) {
            let (x0, x1) = p.x_range.unwrap_or_else(|| data_range(p, true));
            let (y0, y1) = p.y_range.unwrap_or_else(|| data_range(p, false));
            let r = match (p.x_log, p.y_log) {
                (false, false) => draw_panel(area, p, lin(x0, x1), lin(y0, y1)),
                (true, false) => draw_panel(area, p, log(x0, x1), lin(y0, y1)),
                (false, true) => draw_panel(area, p, lin(x0, x1), log(y0, y1)),
                (true, true) => draw_panel(area, p, log(x0, x1), log(y0, y1)),
            };
            r.map_err(|m| self.err(m))?;
        }
        draw_legend(&legend, &self.legend_rows()).map_err(|m| self.err(m))
    }
}

/// Colour and dash pattern of each series of a panel: ours from the palette,
/// references in greys, each counted in its own group.
fn styles(p: &Panel) -> Vec<(RGBColor, (u32, u32))> {
    let (mut ours, mut refs) = (0, 0);
    p.series
        .iter()
        .map(|s| {
            if s.reference {
                refs += 1;
                (
                    REFERENCE[(refs - 1) % REFERENCE.len()],
                    DASHES[(refs - 1) % DASHES.len()],
                )
            } else {
                ours += 1;
                (
                    PALETTE[(ours - 1) % PALETTE.len()],
                    DASHES[(ours - 1) % DASHES.len()],
                )
            }
        })
        .collect()
}

fn lin(a: f64, b: f64) -> RangedCoordf64 {
    (a..b).into()
}

/// A log axis with ticks at 1-2-5 × 10^k inside the range (and every integer
/// multiple when that gives fewer than three), so a range under a decade
/// still has labels.
fn log(a: f64, b: f64) -> plotters::coord::combinators::WithKeyPoints<LogCoord<f64>> {
    let ticks = |mults: &[f64]| -> Vec<f64> {
        let mut v = vec![];
        let (k0, k1) = (a.log10().floor() as i32, b.log10().ceil() as i32);
        for k in k0..=k1 {
            for m in mults {
                let t = m * 10f64.powi(k);
                if t >= a && t <= b {
                    v.push(t);
                }
            }
        }
        v
    };
    let mut t = ticks(&[1.0, 2.0, 5.0]);
    if t.len() < 3 {
        t = ticks(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
    }
    if t.len() < 3 {
        t = ticks(&[1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
    }
    (a..b).log_scale().with_key_points(t)
}

#[derive(Clone, Copy, Debug)]
enum Legend {
    Series(Mark, RGBColor),
    Band,
    Arrow,
}

fn legend_width(label: &str) -> usize {
    // ~8.5 px per character at the legend's font size, plus the swatch
    48 + label.chars().count() * 17 / 2
}

fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    rows: &[Vec<(String, Legend)>],
) -> Result<(), String> {
    let font = ("sans-serif", 16).into_font().color(&BLACK);
    for (k, row) in rows.iter().enumerate() {
        let y = k as i32 * LEGEND_ROW as i32 + 12;
        let mut x = 10i32;
        for (label, kind) in row {
            match kind {
                Legend::Series(mark, c) => {
                    if *mark != Mark::Points {
                        area.draw(&PathElement::new(
                            vec![(x, y), (x + 28, y)],
                            c.stroke_width(2),
                        ))
                        .map_err(|e| e.to_string())?;
                    }
                    if matches!(mark, Mark::Points | Mark::LinePoints) {
                        area.draw(&Circle::new((x + 14, y), 4, c.filled()))
                            .map_err(|e| e.to_string())?;
                    }
                }
                Legend::Band => area
                    .draw(&Rectangle::new(
                        [(x, y - 6), (x + 28, y + 6)],
                        BAND.mix(0.35).filled(),
                    ))
                    .map_err(|e| e.to_string())?,
                Legend::Arrow => area
                    .draw(&PathElement::new(
                        vec![(x, y), (x + 28, y)],
                        BLACK.stroke_width(1),
                    ))
                    .map_err(|e| e.to_string())?,
            }
            area.draw(&Text::new(label.clone(), (x + 34, y - 7), font.clone()))
                .map_err(|e| e.to_string())?;
            x += legend_width(label) as i32;
        }
    }
    Ok(())
}

/// Data range of a panel axis with a 5 % margin (log axes: a factor).
fn data_range(p: &Panel, x_axis: bool) -> (f64, f64) {
    let log = if x_axis { p.x_log } else { p.y_log };
    let mut vals: Vec<f64> = vec![];
    for s in &p.series {
        for (k, &(x, y)) in s.points.iter().enumerate() {
            if x_axis {
                vals.push(x);
            } else {
                let e = s
                    .errors
                    .get(k)
                    .copied()
                    .filter(|e| e.is_finite())
                    .unwrap_or(0.0);
                vals.push(y - e);
                vals.push(y + e);
            }
        }
    }
    for b in &p.bands {
        let (a, c) = if x_axis { b.x } else { b.y };
        vals.push(a);
        vals.push(c);
    }
    for a in &p.arrows {
        for &(x, y, dx, dy) in &a.items {
            if x_axis {
                vals.extend([x, x + dx]);
            } else {
                vals.extend([y, y + dy]);
            }
        }
    }
    let vals: Vec<f64> = vals
        .into_iter()
        .filter(|v| v.is_finite() && (!log || *v > 0.0))
        .collect();
    let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !lo.is_finite() {
        return if log { (0.1, 10.0) } else { (0.0, 1.0) };
    }
    if log {
        return (lo / 1.3, hi * 1.3);
    }
    let span = if hi > lo { hi - lo } else { lo.abs().max(1.0) };
    (lo - 0.05 * span, hi + 0.05 * span)
}

/// Tick labels: short, without float noise (0.25, 1.5e-3, 2000).
pub fn tick(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        let s = format!("{v:.1e}");
        return s.replace(".0e", "e");
    }
    let mut s = format!("{v:.4}");
    while s.contains('.') && (s.ends_with('0') || s.ends_with('.')) {
        s.pop();
    }
    s
}

fn draw_panel<DB: DrawingBackend, X, Y>(
    area: &DrawingArea<DB, Shift>,
    p: &Panel,
    xs: X,
    ys: Y,
) -> Result<(), String>
where
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 19))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(xs, ys)
        .map_err(e)?;
    let fx = |v: &f64| tick(*v);
    chart
        .configure_mesh()
        .x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .x_labels(7)
        .y_labels(7)
        .x_label_formatter(&fx)
        .y_label_formatter(&fx)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 16))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.08))
        .draw()
        .map_err(e)?;
    for b in &p.bands {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(b.x.0, b.y.0), (b.x.1, b.y.1)],
                BAND.mix(0.35).filled(),
            )))
            .map_err(e)?;
    }
    for a in &p.arrows {
        for &(x, y, dx, dy) in &a.items {
            let head = arrow_head(x, y, dx, dy);
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(x, y), (x + dx, y + dy)],
                    BLACK.stroke_width(1),
                )))
                .map_err(e)?;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    head,
                    BLACK.stroke_width(1),
                )))
                .map_err(e)?;
        }
    }
    for (s, (colour, (dash, gap))) in p.series.iter().zip(styles(p)) {
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        match s.mark {
            Mark::Line | Mark::LinePoints => {
                chart
                    .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
                    .map_err(e)?;
            }
            Mark::Dashed => {
                chart
                    .draw_series(DashedLineSeries::new(
                        pts.clone(),
                        dash,
                        gap,
                        colour.stroke_width(2),
                    ))
                    .map_err(e)?;
            }
            Mark::Points => {}
        }
        if matches!(s.mark, Mark::Points | Mark::LinePoints) {
            chart
                .draw_series(
                    pts.iter()
                        .map(|&(x, y)| Circle::new((x, y), 4, colour.filled())),
                )
                .map_err(e)?;
        }
        for (k, &(x, y)) in s.points.iter().enumerate() {
            if let Some(&err) = s.errors.get(k) {
                if err.is_finite() && err > 0.0 && x.is_finite() && y.is_finite() {
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            vec![(x, y - err), (x, y + err)],
                            colour.stroke_width(1),
                        )))
                        .map_err(e)?;
                    // caps: 4 px either side, in pixel space
                    for yy in [y - err, y + err] {
                        let (px, py) = chart.backend_coord(&(x, yy));
                        let (bx, by) = chart.plotting_area().get_base_pixel();
                        let (px, py) = (px - bx, py - by);
                        chart
                            .plotting_area()
                            .strip_coord_spec()
                            .draw(&PathElement::new(
                                vec![(px - 4, py), (px + 4, py)],
                                colour.stroke_width(1),
                            ))
                            .map_err(e)?;
                    }
                }
            }
        }
    }
    Ok(())
}

/// Two short strokes at the tip of an arrow (data units).
fn arrow_head(x: f64, y: f64, dx: f64, dy: f64) -> Vec<(f64, f64)> {
    let (tx, ty) = (x + dx, y + dy);
    let (c, s) = (0.9396926f64, 0.3420201f64); // ±20°
    let (bx, by) = (-dx * 0.35, -dy * 0.35);
    vec![
        (tx + c * bx - s * by, ty + s * bx + c * by),
        (tx, ty),
        (tx + c * bx + s * by, ty - s * bx + c * by),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_short() {
        assert_eq!(tick(0.25), "0.25");
        assert_eq!(tick(2.0), "2");
        assert_eq!(tick(0.0015), "0.0015");
        assert_eq!(tick(0.0001), "1e-4");
        assert_eq!(tick(0.3000000000000001), "0.3");
        assert_eq!(tick(0.0), "0");
    }

    #[test]
    fn a_figure_renders_to_svg_with_its_labels() {
        let f = Figure {
            id: "t".into(),
            regenerates: "test".into(),
            caption: "c".into(),
            panels: vec![Panel {
                title: "Title".into(),
                x_label: "Fr".into(),
                y_label: "S (1/rev)".into(),
                series: vec![
                    Series::ours("ours", vec![(0.25, 0.5), (1.0, 0.3)], Mark::LinePoints)
                        .with_errors(vec![0.05, 0.02]),
                    Series::reference("paper", vec![(0.25, 0.4), (1.0, 0.2)], Mark::Dashed),
                ],
                bands: vec![Band {
                    label: "paper band".into(),
                    x: (0.9, 1.1),
                    y: (0.1, 0.2),
                }],
                ..Default::default()
            }],
        };
        let svg = f.svg().unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..60]);
        for label in ["Title", "Fr", "S (1/rev)", "ours", "paper", "paper band"] {
            assert!(
                svg.contains(&format!(">\n{label}\n</text>")),
                "missing {label}"
            );
        }
    }
}
