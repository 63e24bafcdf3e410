//! Figures: pressure traces (paper Fig. 2f / S5), a valve timing chart (Fig. S2d), and one
//! builder of x–y charts ([`SeriesFigure`]: panels of dots, lines and dashed lines) that draws
//! the sweep curves of f and e against p_high (Fig. 2g, 2h, [`CurveFigure`]) and the fit plots
//! (samples against the fitted model). SVG or PNG, chosen by the file extension.
//!
//! Text is drawn with DejaVu Sans embedded in the binary (ab_glyph, see [`crate::png`]), so
//! PNGs need no system font; SVGs name the family `sans-serif` and the viewer picks the face.

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

const FONT: &str = "sans-serif";

/// Colours of successive series: tank black, then chambers, then the rest.
const COLORS: [RGBColor; 13] = [
    RGBColor(0, 0, 0),
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(127, 127, 127),
    RGBColor(174, 199, 232),
    RGBColor(255, 152, 150),
];

/// Black only for series 0 (the tank); the others cycle through the colours.
pub(crate) fn color(i: usize) -> RGBColor {
    if i == 0 {
        COLORS[0]
    } else {
        COLORS[1 + (i - 1) % (COLORS.len() - 1)]
    }
}

/// Most points drawn per line: a 1 kHz trace over many seconds would make SVGs of megabytes
/// without a visible difference.
const MAX_POINTS: usize = 3000;

/// The image format of a plot file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Svg,
    Png,
}

impl Format {
    pub fn of(path: &Path) -> Result<Format, String> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("svg") => Ok(Format::Svg),
            Some("png") => Ok(Format::Png),
            _ => Err(format!(
                "plot file '{}': the extension must be .svg or .png (it chooses the format)",
                path.display()
            )),
        }
    }
}

/// A figure that can be drawn on any plotters backend.
pub trait Figure {
    /// Pixel size (also the SVG's nominal size).
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static;
}

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are a well-formed TTF shipped by the `dejavu` crate; a failure here is a
        // build defect, reported on the first text drawn (FontUnavailable), not a panic.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    });
}

/// Draws `fig` into `path`, in the format its extension names, whole or not at all
/// ([`crate::atomic::write_atomic`]: a full disk leaves no truncated plot behind).
pub fn render(path: &Path, fig: &impl Figure) -> Result<(), String> {
    let format = Format::of(path)?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("cannot create folder '{}': {e}", dir.display()))?;
    }
    register_font();
    let fail = |e: String| format!("plot '{}': {e}", path.display());
    crate::atomic::write_atomic(path, |tmp| match format {
        Format::Svg => {
            let root = SVGBackend::new(tmp, fig.size()).into_drawing_area();
            fig.draw(&root)?;
            root.present().map_err(|e| e.to_string())
        }
        Format::Png => {
            let root = crate::png::PngBackend::new(tmp, fig.size())?.into_drawing_area();
            fig.draw(&root)?;
            root.present().map_err(|e| e.to_string())
        }
    })
    .map_err(fail)
}

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// Every `k`-th sample so that at most [`MAX_POINTS`] remain, the last one always kept.
fn thin(n: usize) -> impl Iterator<Item = usize> {
    let k = n.div_ceil(MAX_POINTS).max(1);
    (0..n)
        .step_by(k)
        .chain((n > 0 && !(n - 1).is_multiple_of(k)).then_some(n - 1))
}

fn range_with_margin(lo: f64, hi: f64, rel: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let span = (hi - lo).abs().max(1e-9 * hi.abs().max(1.0)).max(1e-12);
    (lo - rel * span, hi + rel * span)
}

/// How a legend entry is drawn.
#[derive(Clone, Copy)]
enum Key {
    Line(RGBColor),
    Dashed(RGBColor),
    Marker(RGBColor),
    Dot(RGBColor),
}

/// Room right of a plot for its legend, px.
const LEGEND_W: u32 = 190;

/// A legend in the right margin, from the plot's top-right corner `at` (absolute pixels), so
/// it never hides a curve.
fn legend<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    at: (i32, i32),
    entries: &[(String, Key)],
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let text = (FONT, 13).into_font().color(&BLACK);
    for (k, (label, key)) in entries.iter().enumerate() {
        let (x, y) = (at.0 + 12, at.1 + 8 + 20 * k as i32);
        match *key {
            Key::Line(c) => root.draw(&PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(2))),
            Key::Dashed(c) => root
                .draw(&PathElement::new(vec![(x, y), (x + 9, y)], c.stroke_width(1)))
                .and_then(|_| root.draw(&PathElement::new(vec![(x + 15, y), (x + 24, y)], c.stroke_width(1)))),
            Key::Marker(c) => root
                .draw(&PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(2)))
                .and_then(|_| root.draw(&Circle::new((x + 12, y), 4, c.filled()))),
            Key::Dot(c) => root.draw(&Circle::new((x + 12, y), 3, c.filled())),
        }
        .map_err(err)?;
        root.draw(&Text::new(label.clone(), (x + 30, y - 7), text.clone()))
            .map_err(err)?;
    }
    Ok(())
}

/// A named line of a panel.
pub struct Line {
    pub label: String,
    pub y: Vec<f64>,
}

/// One mechanism's pressures over a time window.
pub struct PressurePanel {
    /// e.g. "IEAR: f = 0.98 Hz, e = 4.1 mWh/cycle".
    pub title: String,
    pub t_s: Vec<f64>,
    /// Gauge kPa; the first is drawn black (the tank).
    pub lines: Vec<Line>,
    /// Thresholds drawn as dashed grey lines, (label, gauge kPa).
    pub levels: Vec<(String, f64)>,
}

/// Pressure traces of tank and chambers, one panel per mechanism (Fig. 2f / S5).
pub struct PressureFigure {
    pub title: String,
    pub panels: Vec<PressurePanel>,
}

impl Figure for PressureFigure {
    fn size(&self) -> (u32, u32) {
        // Each panel is tall enough for its legend (a quadruped has 12 chambers).
        let entries = self
            .panels
            .iter()
            .map(|p| p.lines.len() + p.levels.len())
            .max()
            .unwrap_or(0) as u32;
        (
            1000 + LEGEND_W,
            60 + 300.max(110 + 20 * entries) * self.panels.len().max(1) as u32,
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE).map_err(err)?;
        let outer = root;
        let root = root.titled(&self.title, (FONT, 22)).map_err(err)?;
        let n = self.panels.len().max(1);
        // One y range for all panels, so mechanisms can be compared by eye.
        let all = self.panels.iter().flat_map(|p| p.lines.iter().flat_map(|l| l.y.iter()));
        let (lo, hi) = all.fold((0.0f64, f64::NEG_INFINITY), |(a, b), &y| (a.min(y), b.max(y)));
        let (y0, y1) = range_with_margin(lo.min(0.0), hi, 0.05);
        for (area, panel) in root.split_evenly((n, 1)).iter().zip(&self.panels) {
            let t0 = panel.t_s.first().copied().unwrap_or(0.0);
            let t1 = panel.t_s.last().copied().unwrap_or(1.0).max(t0 + 1e-6);
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, (FONT, 17))
                .margin(10)
                .margin_right(LEGEND_W)
                .x_label_area_size(45)
                .y_label_area_size(65)
                .build_cartesian_2d(t0..t1, y0..y1)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("time (s)")
                .y_desc("gauge pressure (kPa)")
                .y_label_formatter(&|v| format!("{v:.0}"))
                .label_style((FONT, 14))
                .axis_desc_style((FONT, 15))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()
                .map_err(err)?;
            let mut keys = Vec::new();
            for (label, level) in &panel.levels {
                let c = RGBColor(150, 150, 150);
                chart
                    .draw_series(DashedLineSeries::new(
                        vec![(t0, *level), (t1, *level)],
                        6,
                        4,
                        c.stroke_width(1),
                    ))
                    .map_err(err)?;
                keys.push((label.clone(), Key::Dashed(c)));
            }
            for (i, line) in panel.lines.iter().enumerate() {
                let c = color(i);
                let pts = thin(line.y.len().min(panel.t_s.len())).map(|k| (panel.t_s[k], line.y[k]));
                chart
                    .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                    .map_err(err)?;
                keys.insert(i, (line.label.clone(), Key::Line(c)));
            }
            legend(outer, chart.backend_coord(&(t1, y1)), &keys)?;
        }
        Ok(())
    }
}

/// One lane of the valve chart: a command and, for a valve, its open degree Γ.
pub struct Lane {
    pub label: String,
    pub command: Vec<bool>,
    pub gamma: Option<Vec<f64>>,
}

/// Valve timing chart: command (step) and open degree Γ per valve against time (Fig. S2d).
pub struct ValveFigure {
    pub title: String,
    /// Upper-case mechanism, put into the legend labels.
    pub mechanism: String,
    pub t_s: Vec<f64>,
    pub lanes: Vec<Lane>,
}

const BLUE_C: RGBColor = RGBColor(31, 119, 180);
const RED_C: RGBColor = RGBColor(214, 39, 40);

/// Height of one lane's 0…1 band inside its slot of height 1.
const LANE_FILL: f64 = 0.75;

impl Figure for ValveFigure {
    fn size(&self) -> (u32, u32) {
        (1000 + LEGEND_W, 150 + 55 * self.lanes.len().max(1) as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE).map_err(err)?;
        let n = self.lanes.len();
        let t0 = self.t_s.first().copied().unwrap_or(0.0);
        let t1 = self.t_s.last().copied().unwrap_or(1.0).max(t0 + 1e-6);
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FONT, 20))
            .margin(10)
            .margin_right(LEGEND_W)
            .x_label_area_size(45)
            .y_label_area_size(90)
            .build_cartesian_2d(t0..t1, -0.15..(n as f64))
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_labels(0)
            .disable_y_mesh()
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(err)?;
        let cmd_style = BLUE_C.stroke_width(2);
        let gamma_style = RED_C.stroke_width(2);
        for (k, lane) in self.lanes.iter().enumerate() {
            // Top lane first, as a reader scans a timing diagram.
            let base = (n - 1 - k) as f64;
            let baseline = RGBColor(200, 200, 200);
            chart
                .draw_series(LineSeries::new(vec![(t0, base), (t1, base)], baseline))
                .map_err(err)?;
            let steps = step_points(&self.t_s, &lane.command, t1)
                .into_iter()
                .map(|(t, on)| (t, base + if on { LANE_FILL } else { 0.0 }));
            chart.draw_series(LineSeries::new(steps, cmd_style)).map_err(err)?;
            if let Some(g) = &lane.gamma {
                let pts = thin(g.len().min(self.t_s.len())).map(|i| (self.t_s[i], base + LANE_FILL * g[i]));
                chart.draw_series(LineSeries::new(pts, gamma_style)).map_err(err)?;
            }
            let (px, py) = chart.backend_coord(&(t0, base + 0.5 * LANE_FILL));
            root.draw(&Text::new(
                lane.label.clone(),
                (px - 85, py - 7),
                (FONT, 14).into_font().color(&BLACK),
            ))
            .map_err(err)?;
        }
        let keys = [
            (format!("{} command (on/off)", self.mechanism), Key::Line(BLUE_C)),
            (format!("{} open degree Γ (0…1)", self.mechanism), Key::Line(RED_C)),
        ];
        legend(root, chart.backend_coord(&(t1, n as f64)), &keys)?;
        Ok(())
    }
}

/// Corner points of a held (zero-order) signal: one point per sample where it changes.
fn step_points(t: &[f64], on: &[bool], t_end: f64) -> Vec<(f64, bool)> {
    let mut out = Vec::new();
    let n = t.len().min(on.len());
    for i in 0..n {
        if i == 0 {
            out.push((t[0], on[0]));
        } else if on[i] != on[i - 1] {
            out.push((t[i], on[i - 1]));
            out.push((t[i], on[i]));
        }
    }
    if let Some(&last) = on[..n].last() {
        out.push((t_end, last));
    }
    out
}

/// How a series of a [`SeriesFigure`] is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Style {
    /// Small dots: measured or derived samples.
    Dots,
    /// A solid line.
    Line,
    /// A dashed line.
    Dashed,
    /// A solid line with a marker at every point (a sweep curve).
    LineMarkers,
}

/// One series; an empty label keeps it out of the legend. Non-finite points are left out.
pub struct Series {
    pub label: String,
    pub color: RGBColor,
    pub style: Style,
    pub points: Vec<(f64, f64)>,
}

impl Series {
    pub fn new(label: &str, color: RGBColor, style: Style, points: Vec<(f64, f64)>) -> Self {
        Series {
            label: label.into(),
            color,
            style,
            points,
        }
    }
    pub fn dots(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Self::new(label, color, Style::Dots, points)
    }
    pub fn line(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Self::new(label, color, Style::Line, points)
    }
    pub fn dashed(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Self::new(label, color, Style::Dashed, points)
    }
}

/// One chart of a [`SeriesFigure`]: series and extra legend keys.
pub struct Panel {
    /// Caption above the chart (none when empty).
    pub title: String,
    pub x_desc: String,
    pub y_desc: String,
    pub series: Vec<Series>,
    /// Legend-only entries (e.g. "ISO 6358 fit" for lines drawn in every test's colour).
    pub keys: Vec<(String, Style, RGBColor)>,
    /// Decimals of the x tick labels (plotters' default when `None`).
    pub x_decimals: Option<usize>,
}

/// Panels stacked vertically, each with its legend in the right margin. The y axis starts at 0
/// when every value is positive (flows, frequencies, energies), so ratios between curves read true.
pub struct SeriesFigure {
    pub title: String,
    pub panels: Vec<Panel>,
}

fn key_of(style: Style, c: RGBColor) -> Key {
    match style {
        Style::Dots => Key::Dot(c),
        Style::Line => Key::Line(c),
        Style::Dashed => Key::Dashed(c),
        Style::LineMarkers => Key::Marker(c),
    }
}

/// The finite points of `s`, at most [`MAX_POINTS`] of them (the last one kept).
fn drawn_points(s: &Series) -> Vec<(f64, f64)> {
    thin(s.points.len())
        .map(|i| s.points[i])
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect()
}

fn draw_panel<DB: DrawingBackend>(
    outer: &DrawingArea<DB, Shift>,
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let drawn: Vec<(&Series, Vec<(f64, f64)>)> = panel.series.iter().map(|s| (s, drawn_points(s))).collect();
    let all = || drawn.iter().flat_map(|(_, p)| p.iter());
    let (xl, xh) = all().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (yl, yh) = all().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let (x0, x1) = range_with_margin(xl, xh, 0.05);
    let (y0, y1) = range_with_margin(yl.min(0.0), yh, 0.08);
    let y0 = if yl >= 0.0 { 0.0 } else { y0 };
    let mut builder = ChartBuilder::on(area);
    if !panel.title.is_empty() {
        builder.caption(&panel.title, (FONT, 16));
    }
    let mut chart = builder
        .margin(10)
        .margin_right(LEGEND_W)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    let decimals = panel.x_decimals;
    let x_label = move |v: &f64| match decimals {
        Some(d) => format!("{v:.d$}"),
        None => format!("{v}"),
    };
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(&panel.x_desc)
        .y_desc(&panel.y_desc)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .light_line_style(RGBColor(235, 235, 235));
    if decimals.is_some() {
        mesh.x_label_formatter(&x_label);
    }
    mesh.draw().map_err(err)?;
    // Dots first, so the fitted lines stay visible on top of dense data.
    for (s, pts) in drawn.iter().filter(|(s, _)| s.style == Style::Dots) {
        let c = s.color.mix(0.6);
        chart
            .draw_series(pts.iter().map(|p| Circle::new(*p, 2, c.filled())))
            .map_err(err)?;
    }
    for (s, pts) in drawn.iter().filter(|(s, _)| s.style != Style::Dots) {
        let style = s.color.stroke_width(2);
        match s.style {
            Style::Dashed => {
                chart
                    .draw_series(DashedLineSeries::new(pts.clone(), 7, 5, style))
                    .map_err(err)?;
            }
            _ => {
                chart.draw_series(LineSeries::new(pts.clone(), style)).map_err(err)?;
            }
        }
        if s.style == Style::LineMarkers {
            chart
                .draw_series(pts.iter().map(|p| Circle::new(*p, 4, s.color.filled())))
                .map_err(err)?;
        }
    }
    let mut entries: Vec<(String, Key)> = panel
        .series
        .iter()
        .filter(|s| !s.label.is_empty())
        .map(|s| (s.label.clone(), key_of(s.style, s.color)))
        .collect();
    entries.extend(panel.keys.iter().map(|(l, st, c)| (l.clone(), key_of(*st, *c))));
    legend(outer, chart.backend_coord(&(x1, y1)), &entries)
}

impl Figure for SeriesFigure {
    fn size(&self) -> (u32, u32) {
        // Each panel is tall enough for its legend.
        let entries = self
            .panels
            .iter()
            .map(|p| p.series.iter().filter(|s| !s.label.is_empty()).count() + p.keys.len())
            .max()
            .unwrap_or(0) as u32;
        (
            1000 + LEGEND_W,
            50 + 460.max(110 + 20 * entries) * self.panels.len().max(1) as u32,
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE).map_err(err)?;
        let titled = root.titled(&self.title, (FONT, 22)).map_err(err)?;
        let n = self.panels.len().max(1);
        for (area, panel) in titled.split_evenly((n, 1)).iter().zip(&self.panels) {
            draw_panel(root, area, panel)?;
        }
        Ok(())
    }
}

/// A curve of a sweep plot; NaN points (stalled or transient runs) are left out.
pub struct Curve {
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

/// y against x, one curve per mechanism/Δp, with markers (Fig. 2g, 2h): one panel of a
/// [`SeriesFigure`].
pub struct CurveFigure {
    pub title: String,
    pub x_desc: String,
    pub y_desc: String,
    pub curves: Vec<Curve>,
}

impl CurveFigure {
    fn series_figure(&self) -> SeriesFigure {
        SeriesFigure {
            title: self.title.clone(),
            panels: vec![Panel {
                title: String::new(),
                x_desc: self.x_desc.clone(),
                y_desc: self.y_desc.clone(),
                series: self
                    .curves
                    .iter()
                    .enumerate()
                    .map(|(i, c)| Series::new(&c.label, color(i + 1), Style::LineMarkers, c.points.clone()))
                    .collect(),
                keys: vec![],
                x_decimals: Some(0),
            }],
        }
    }
}

impl Figure for CurveFigure {
    fn size(&self) -> (u32, u32) {
        (900 + LEGEND_W, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        self.series_figure().draw(root)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_keeps_first_and_last_and_bounds_the_count() {
        let idx: Vec<usize> = thin(10_001).collect();
        assert!(idx.len() <= MAX_POINTS + 1);
        assert_eq!(idx.first(), Some(&0));
        assert_eq!(idx.last(), Some(&10_000));
        assert_eq!(thin(5).collect::<Vec<_>>(), vec![0, 1, 2, 3, 4]);
    }

    #[test]
    fn a_series_is_thinned_to_finite_points_and_keeps_its_last() {
        let mut pts: Vec<(f64, f64)> = (0..10_001).map(|i| (i as f64, 0.0)).collect();
        pts[3] = (3.0, f64::NAN);
        let t = drawn_points(&Series::dots("", color(1), pts));
        assert!(t.len() <= MAX_POINTS + 1);
        assert!(t.iter().all(|(x, y)| x.is_finite() && y.is_finite()));
        assert_eq!(t.last(), Some(&(10_000.0, 0.0)));
    }

    #[test]
    fn a_series_figure_draws_to_svg_with_its_legend() {
        let fig = SeriesFigure {
            title: "t".into(),
            panels: vec![Panel {
                title: "p".into(),
                x_desc: "x".into(),
                y_desc: "y".into(),
                series: vec![
                    Series::dots("samples", color(1), vec![(0.0, 1.0), (1.0, 2.0)]),
                    Series::line("", color(1), vec![(0.0, 1.0), (1.0, 2.0)]),
                ],
                keys: vec![("fit".into(), Style::Line, color(0))],
                x_decimals: None,
            }],
        };
        register_font();
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, fig.size()).into_drawing_area();
            fig.draw(&root).unwrap();
            root.present().unwrap();
        }
        // plotters writes each text on its own line.
        assert!(
            svg.contains("\nsamples\n") && svg.contains("\nfit\n"),
            "legend missing: {svg}"
        );
    }

    #[test]
    fn step_points_put_two_corners_at_each_switch() {
        let t = [0.0, 1.0, 2.0, 3.0];
        let p = step_points(&t, &[false, true, true, false], 4.0);
        assert_eq!(
            p,
            vec![
                (0.0, false),
                (1.0, false),
                (1.0, true),
                (3.0, true),
                (3.0, false),
                (4.0, false)
            ]
        );
    }

    #[test]
    fn the_extension_chooses_the_format() {
        assert_eq!(Format::of(Path::new("a/b.SVG")).unwrap(), Format::Svg);
        assert_eq!(Format::of(Path::new("b.png")).unwrap(), Format::Png);
        assert!(Format::of(Path::new("b.pdf")).unwrap_err().contains(".svg or .png"));
    }
}
