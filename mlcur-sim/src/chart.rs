//! Pictures of every task (plotters, SVG and PNG): a picture is panels side by side, drawn on
//! either backend. Text uses DejaVu Sans, embedded, so PNGs carry their labels without system
//! fonts.

use std::path::Path;
use std::sync::Once;

use plotters::coord::{CoordTranslate, Shift};
use plotters::prelude::*;

/// A drawing area of any backend.
pub type Area<'a, DB> = DrawingArea<DB, Shift>;

/// A picture made of panels side by side, drawn on any plotters backend.
pub trait Picture {
    /// Panels, left to right, then row by row.
    fn panels(&self) -> usize;
    /// Panels per row (default: all in one row).
    fn columns(&self) -> usize {
        self.panels()
    }
    /// Draws panel `index` on `area`.
    fn draw<DB: DrawingBackend>(&self, index: usize, area: &Area<'_, DB>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static;
}

/// A panel that draws itself; a slice of panels is a [`Picture`].
pub trait Panel {
    /// Draws the panel on `area`.
    fn draw<DB: DrawingBackend>(&self, area: &Area<'_, DB>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static;
}

impl<P: Panel> Picture for [P] {
    fn panels(&self) -> usize {
        self.len()
    }

    fn draw<DB: DrawingBackend>(&self, index: usize, area: &Area<'_, DB>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        self[index].draw(area)
    }
}

/// Colours of mixture components (tab10 without its blue and orange, which mark data).
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(23, 190, 207),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
];

/// The 2-sigma ellipse of a 2-D Gaussian with covariance [a, b; b, d], as a closed path.
pub fn ellipse(mean: [f64; 2], [a, b, d]: [f64; 3]) -> Vec<(f64, f64)> {
    let half = 0.5 * (a - d);
    let root = (half * half + b * b).sqrt();
    let (l1, l2) = (0.5 * (a + d) + root, (0.5 * (a + d) - root).max(0.0));
    let angle = 0.5 * (2.0 * b).atan2(a - d);
    (0..=72)
        .map(|i| {
            let t = i as f64 / 72.0 * std::f64::consts::TAU;
            let (u, v) = (2.0 * l1.sqrt() * t.cos(), 2.0 * l2.sqrt() * t.sin());
            (
                mean[0] + u * angle.cos() - v * angle.sin(),
                mean[1] + u * angle.sin() + v * angle.cos(),
            )
        })
        .collect()
}

/// Draws the chart's legend of labelled series at `position`.
pub fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    plotting(
        chart
            .configure_series_labels()
            .position(position)
            .label_font(("sans-serif", 12))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.3))
            .draw(),
    )
}

/// Plotters' errors as anyhow's (they borrow the backend's error type).
pub fn plotting<T, E: std::fmt::Display>(r: Result<T, E>) -> anyhow::Result<T> {
    r.map_err(|e| anyhow::anyhow!("plotting: {e}"))
}

fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded font is valid: registering it cannot fail.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

fn grid(picture: &(impl Picture + ?Sized)) -> (usize, usize) {
    let columns = picture.columns().clamp(1, picture.panels().max(1));
    (picture.panels().div_ceil(columns).max(1), columns)
}

fn draw_all<DB: DrawingBackend>(
    root: Area<'_, DB>,
    picture: &(impl Picture + ?Sized),
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let (rows, columns) = grid(picture);
    for (i, area) in root.split_evenly((rows, columns)).iter().enumerate().take(picture.panels()) {
        picture.draw(i, area)?;
    }
    plotting(root.present())
}

/// Writes `<stem>.svg` and `<stem>.png` of the same picture, `panel` pixels per panel.
pub fn write(
    dir: &Path,
    stem: &str,
    panel: (u32, u32),
    picture: &(impl Picture + ?Sized),
) -> anyhow::Result<()> {
    fonts();
    let (rows, columns) = grid(picture);
    let size = (panel.0 * columns as u32, panel.1 * rows as u32);
    let svg = dir.join(format!("{stem}.svg"));
    draw_all(SVGBackend::new(&svg, size).into_drawing_area(), picture)?;
    let png = dir.join(format!("{stem}.png"));
    draw_all(BitMapBackend::new(&png, size).into_drawing_area(), picture)
}

/// One line of a [`Lines`] panel: points (x, mean, spread), drawn as the mean with a band of
/// mean +- spread.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Colour of the line and its band.
    pub colour: RGBColor,
    /// (x, mean, spread) by increasing x.
    pub points: Vec<(f64, f64, f64)>,
}

/// A panel of lines with bands against one axis, titled and labelled.
#[derive(Debug, Clone)]
pub struct Lines {
    /// Title above the panel.
    pub title: String,
    /// Label of the x axis, with its unit.
    pub x_desc: String,
    /// Label of the y axis, with its unit.
    pub y_desc: String,
    /// The lines.
    pub series: Vec<Series>,
    /// A log-scale x axis (for sizes that double).
    pub log_x: bool,
    /// A log-scale y axis (for times over decades).
    pub log_y: bool,
    /// Where the legend goes.
    pub legend: SeriesLabelPosition,
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    // All values equal (a rate that stays zero): an axis of width one around them.
    if hi - lo < 1e-9 {
        return (lo - 0.5, hi + 0.5);
    }
    let pad = 0.08 * (hi - lo).max(1e-9);
    (lo - pad, hi + pad)
}

/// A value on an axis: log10 of it on a log axis (the panel draws log axes as linear ones over
/// the logarithms, and labels them with the values).
fn on_axis(v: f64, log: bool) -> f64 {
    if log { v.max(f64::MIN_POSITIVE).log10() } else { v }
}

fn tick_label(v: f64, log: bool) -> String {
    let v = if log { 10f64.powf(v) } else { v };
    if v != 0.0 && (v.abs() >= 1e4 || v.abs() < 1e-2) {
        format!("{v:.0e}")
    } else if v.fract().abs() < 1e-9 {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}

impl Panel for Lines {
    fn draw<DB: DrawingBackend>(&self, area: &Area<'_, DB>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        plotting(area.fill(&WHITE))?;
        let (lx, ly) = (self.log_x, self.log_y);
        // Points on the axes: (x, mean, low, high); a band that reaches below zero on a log
        // axis stops at the mean.
        let series: Vec<Vec<(f64, f64, f64, f64)>> = self
            .series
            .iter()
            .map(|s| {
                s.points
                    .iter()
                    .map(|&(x, m, d)| {
                        let low = if ly && m - d <= 0.0 { m } else { m - d };
                        (on_axis(x, lx), on_axis(m, ly), on_axis(low, ly), on_axis(m + d, ly))
                    })
                    .collect()
            })
            .collect();
        let (x0, x1) = range(series.iter().flatten().map(|p| p.0));
        let (y0, y1) = range(series.iter().flatten().flat_map(|p| [p.2, p.3]));
        // Rates, distances and times start at zero on a linear axis; a log axis spans decades,
        // so it gets room above the data for the legend.
        let y0 = if !ly && series.iter().flatten().all(|p| p.2 >= 0.0) { 0.0 } else { y0 };
        let y1 = if ly { y1 + 0.3 * (y1 - y0) } else { y1 };
        let mut chart = plotting(
            ChartBuilder::on(area)
                .margin(12)
                .caption(self.title.as_str(), ("sans-serif", 16))
                .x_label_area_size(40)
                .y_label_area_size(56)
                .build_cartesian_2d(x0..x1, y0..y1),
        )?;
        let fx = |v: &f64| tick_label(*v, lx);
        let fy = |v: &f64| tick_label(*v, ly);
        plotting(
            chart
                .configure_mesh()
                .x_desc(self.x_desc.as_str())
                .y_desc(self.y_desc.as_str())
                .x_label_formatter(&fx)
                .y_label_formatter(&fy)
                .label_style(("sans-serif", 12))
                .axis_desc_style(("sans-serif", 14))
                .light_line_style(WHITE)
                .draw(),
        )?;
        for (s, points) in self.series.iter().zip(&series) {
            let mut band: Vec<(f64, f64)> = points.iter().map(|p| (p.0, p.3)).collect();
            band.extend(points.iter().rev().map(|p| (p.0, p.2)));
            plotting(chart.draw_series(std::iter::once(Polygon::new(band, s.colour.mix(0.2)))))?;
            let colour = s.colour;
            plotting(chart.draw_series(LineSeries::new(
                points.iter().map(|p| (p.0, p.1)),
                colour.stroke_width(2),
            )))?
            .label(s.label.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
            });
            plotting(
                chart.draw_series(
                    points.iter().map(|p| Circle::new((p.0, p.1), 3, colour.filled())),
                ),
            )?;
        }
        legend(&mut chart, self.legend.clone())
    }
}
