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
    /// Panels, left to right.
    fn panels(&self) -> usize;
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

fn draw_all<DB: DrawingBackend>(
    root: Area<'_, DB>,
    picture: &(impl Picture + ?Sized),
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    for (i, area) in root.split_evenly((1, picture.panels())).iter().enumerate() {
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
    let size = (panel.0 * picture.panels() as u32, panel.1);
    let svg = dir.join(format!("{stem}.svg"));
    draw_all(SVGBackend::new(&svg, size).into_drawing_area(), picture)?;
    let png = dir.join(format!("{stem}.png"));
    draw_all(BitMapBackend::new(&png, size).into_drawing_area(), picture)
}
