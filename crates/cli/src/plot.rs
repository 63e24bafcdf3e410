//! Figures: pressure traces (paper Fig. 2f / S5), a valve timing chart (Fig. S2d) and sweep
//! curves of f and e against p_high (Fig. 2g, 2h). SVG or PNG, chosen by the file extension.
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

/// A curve of a sweep plot; NaN points (stalled or transient runs) are left out.
pub struct Curve {
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

/// y against x, one curve per mechanism/Δp, with markers (Fig. 2g, 2h).
pub struct CurveFigure {
    pub title: String,
    pub x_desc: String,
    pub y_desc: String,
    pub curves: Vec<Curve>,
}

impl Figure for CurveFigure {
    fn size(&self) -> (u32, u32) {
        (900 + LEGEND_W, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE).map_err(err)?;
        let finite = || {
            self.curves
                .iter()
                .flat_map(|c| c.points.iter())
                .filter(|(x, y)| x.is_finite() && y.is_finite())
        };
        let (xl, xh) = finite().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (x, _)| {
            (a.min(*x), b.max(*x))
        });
        let (yl, yh) = finite().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (_, y)| {
            (a.min(*y), b.max(*y))
        });
        let (x0, x1) = range_with_margin(xl, xh, 0.05);
        // f and e are positive: the axis starts at 0 so ratios between curves read true.
        let (y0, y1) = range_with_margin(yl.min(0.0), yh, 0.08);
        let y0 = if yl >= 0.0 { 0.0 } else { y0 };
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FONT, 20))
            .margin(12)
            .margin_right(LEGEND_W)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(&self.x_desc)
            .y_desc(&self.y_desc)
            .x_label_formatter(&|v| format!("{v:.0}"))
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(err)?;
        let mut keys = Vec::new();
        for (i, c) in self.curves.iter().enumerate() {
            let col = color(i + 1);
            let pts: Vec<(f64, f64)> = c
                .points
                .iter()
                .copied()
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))
                .map_err(err)?;
            chart
                .draw_series(pts.iter().map(|p| Circle::new(*p, 4, col.filled())))
                .map_err(err)?;
            keys.push((c.label.clone(), Key::Marker(col)));
        }
        legend(root, chart.backend_coord(&(x1, y1)), &keys)?;
        Ok(())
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
