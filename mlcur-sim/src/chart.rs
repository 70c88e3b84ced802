//! Pictures of every task (plotters, SVG and PNG): a picture is panels side by side, drawn on
//! either backend. Text uses DejaVu Sans, embedded, so PNGs carry their labels without system
//! fonts.

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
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

fn draw_all<DB: DrawingBackend>(root: Area<'_, DB>, picture: &impl Picture) -> anyhow::Result<()>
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
    picture: &impl Picture,
) -> anyhow::Result<()> {
    fonts();
    let size = (panel.0 * picture.panels() as u32, panel.1);
    let svg = dir.join(format!("{stem}.svg"));
    draw_all(SVGBackend::new(&svg, size).into_drawing_area(), picture)?;
    let png = dir.join(format!("{stem}.png"));
    draw_all(BitMapBackend::new(&png, size).into_drawing_area(), picture)
}
