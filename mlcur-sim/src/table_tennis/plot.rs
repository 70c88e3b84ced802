//! Pictures of the table tennis run: the paper's Fig. 3 (valid strikes and landing error
//! against K) and Fig. 4 (against n_eff), a top view of the table with the landing points and
//! ball paths of EM and ML-Cur, and ML-Cur's context Gaussians over the training contexts
//! coloured by stroke.

use std::path::Path;

use mlcur_core::table_tennis::{CONTEXT_HIGH, CONTEXT_LOW, TABLE_X, TABLE_Y};
use plotters::prelude::*;

use super::demonstrator::Stroke;
use super::run::{
    ContextGaussian, N_EFF_SWEEP_COMPONENTS, SeedRun, Summary, TableTennisConfig,
    context_gaussians, curricula, strikes_with_paths,
};
use super::scene::Scene;
use crate::chart::{Area, PALETTE, Panel, Picture, ellipse, legend, plotting, write};

const BLUE_: RGBColor = RGBColor(31, 119, 180);
const ORANGE: RGBColor = RGBColor(230, 120, 20);
const GREEN_: RGBColor = RGBColor(44, 160, 44);
const GREY: RGBColor = RGBColor(120, 120, 120);
const PURPLE: RGBColor = RGBColor(148, 103, 189);
const RED_: RGBColor = RGBColor(214, 39, 40);
const BROWN: RGBColor = RGBColor(140, 86, 75);
const TEAL: RGBColor = RGBColor(23, 190, 207);

/// A curve: (x, mean, std) points.
struct Curve {
    name: String,
    colour: RGBColor,
    points: Vec<(f64, f64, f64)>,
}

/// One panel of curves over categories (the x values, evenly spaced), with horizontal
/// reference lines and an optional vertical marker at a value between the categories.
struct Curves {
    title: String,
    x_label: String,
    y_label: String,
    x_values: Vec<f64>,
    y_range: (f64, f64),
    curves: Vec<Curve>,
    levels: Vec<(String, RGBColor, f64)>,
    marker: Option<(String, f64)>,
}

impl Panel for Curves {
    fn draw<DB: DrawingBackend>(&self, area: &Area<'_, DB>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        plotting(area.fill(&WHITE))?;
        let n = self.x_values.len();
        let (x0, x1) = (-0.5, n as f64 - 0.5);
        let (y0, y1) = self.y_range;
        // The legend gets a column of its own right of the chart: with a level per reference
        // row and a curve per learner it would cover some of them anywhere inside.
        let mut entries: Vec<(&str, RGBColor, bool)> =
            self.levels.iter().map(|(name, colour, _)| (name.as_str(), *colour, true)).collect();
        entries.extend(self.marker.iter().map(|(name, _)| (name.as_str(), GREY, true)));
        entries.extend(self.curves.iter().map(|c| (c.name.as_str(), c.colour, false)));
        let longest = entries.iter().map(|e| e.0.chars().count()).max().unwrap_or(0);
        let width = i32::try_from(area.dim_in_pixel().0).unwrap_or(i32::MAX);
        let legend_px = (7 * i32::try_from(longest).unwrap_or(40) + 40).min(width / 2);
        let (plot, side) = area.split_horizontally(width - legend_px);
        let mut chart = plotting(
            ChartBuilder::on(&plot)
                .margin(12)
                .caption(self.title.as_str(), ("sans-serif", 16))
                .x_label_area_size(42)
                .y_label_area_size(56)
                .build_cartesian_2d(x0..x1, y0..y1),
        )?;
        let tick = |x: &f64| {
            let i = x.round();
            match self.x_values.get(i as usize) {
                Some(v) if (x - i).abs() < 1e-6 && i >= 0.0 => format!("{v}"),
                _ => String::new(),
            }
        };
        plotting(
            chart
                .configure_mesh()
                .x_labels(n)
                .x_label_formatter(&tick)
                .x_desc(self.x_label.as_str())
                .y_desc(self.y_label.as_str())
                .label_style(("sans-serif", 13))
                .axis_desc_style(("sans-serif", 15))
                .light_line_style(WHITE)
                .draw(),
        )?;
        for (_, colour, y) in &self.levels {
            let style = colour.stroke_width(2);
            plotting(chart.draw_series(DashedLineSeries::new([(x0, *y), (x1, *y)], 6, 4, style)))?;
        }
        if let Some((_, value)) = &self.marker {
            let x = self.position(*value);
            let style = GREY.stroke_width(1);
            plotting(chart.draw_series(DashedLineSeries::new([(x, y0), (x, y1)], 3, 3, style)))?;
        }
        for c in &self.curves {
            let style = c.colour.stroke_width(2);
            let line: Vec<(f64, f64)> =
                c.points.iter().map(|&(x, m, _)| (self.position(x), m)).collect();
            plotting(chart.draw_series(LineSeries::new(line.clone(), style)))?;
            plotting(
                chart.draw_series(line.iter().map(|&p| Circle::new(p, 4, c.colour.filled()))),
            )?;
            // One standard deviation over the seeds.
            plotting(chart.draw_series(c.points.iter().filter(|p| p.2 > 0.0).map(
                |&(x, m, s)| {
                    let x = self.position(x);
                    PathElement::new([(x, m - s), (x, m + s)], c.colour.stroke_width(1))
                },
            )))?;
        }
        // Level lines dashed, curves solid with their point marker; top aligned with the chart.
        for (i, (name, colour, dashed)) in entries.iter().enumerate() {
            let y = 48 + 18 * i32::try_from(i).unwrap_or(0);
            let style = colour.stroke_width(2);
            if *dashed {
                plotting(side.draw(&PathElement::new([(4, y), (11, y)], style)))?;
                plotting(side.draw(&PathElement::new([(16, y), (24, y)], style)))?;
            } else {
                plotting(side.draw(&PathElement::new([(4, y), (24, y)], style)))?;
                plotting(side.draw(&Circle::new((14, y), 4, colour.filled())))?;
            }
            let font = ("sans-serif", 12).into_font().color(&BLACK);
            plotting(side.draw(&Text::new(name.to_string(), (30, y - 7), font)))?;
        }
        Ok(())
    }
}

impl Curves {
    /// Where value `v` sits on the axis: its category, or between two, in log scale.
    fn position(&self, v: f64) -> f64 {
        let x = &self.x_values;
        match x.iter().position(|&u| u >= v) {
            Some(0) => 0.0,
            None => x.len().saturating_sub(1) as f64,
            Some(i) => {
                let t = (v.ln() - x[i - 1].ln()) / (x[i].ln() - x[i - 1].ln());
                i as f64 - 1.0 + t
            }
        }
    }
}

fn curve(
    summary: &[Summary],
    name: &str,
    colour: RGBColor,
    x: impl Fn(&Summary) -> Option<f64>,
    distance: bool,
) -> Curve {
    let points = summary
        .iter()
        .filter_map(|s| {
            let v = if distance { s.distance } else { s.valid_rate };
            Some((x(s)?, v.mean, v.std)).filter(|p| p.1.is_finite())
        })
        .collect();
    Curve { name: name.into(), colour, points }
}

fn level(
    summary: &[Summary],
    family: &str,
    colour: RGBColor,
    distance: bool,
) -> Option<(String, RGBColor, f64)> {
    let s = summary.iter().find(|s| s.family == family)?;
    let v = if distance { s.distance.mean } else { s.valid_rate.mean };
    v.is_finite().then(|| (family.to_string(), colour, v))
}

/// The y range: rates from 0 to 1, errors from 0 to a little above the data.
fn y_range(curves: &[Curve], levels: &[(String, RGBColor, f64)], distance: bool) -> (f64, f64) {
    if !distance {
        return (0.0, 1.05);
    }
    let top = curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.1 + p.2))
        .chain(levels.iter().map(|l| l.2))
        .fold(0.1f64, f64::max);
    (0.0, 1.1 * top)
}

/// "1 seed", "5 seeds".
fn seeds_text(seeds: usize) -> String {
    if seeds == 1 { "1 seed".into() } else { format!("{seeds} seeds") }
}

/// Fig. 3: valid strike rate and landing error of ML-Cur and EM against K, with the reference
/// rows as levels.
fn against_components(
    dir: &Path,
    cfg: &TableTennisConfig,
    summary: &[Summary],
) -> anyhow::Result<()> {
    let ks = &cfg.components;
    let in_sweep = |family: &'static str| {
        move |s: &Summary| {
            (s.family == family && ks.contains(&s.components) && !s.method.contains("n_eff="))
                .then_some(s.components as f64)
        }
    };
    let panels = [false, true].map(|distance| {
        let mut curves = vec![
            curve(summary, "ML-Cur", BLUE_, in_sweep("ML-Cur"), distance),
            curve(summary, "EM", ORANGE, in_sweep("EM"), distance),
        ];
        // The other baselines, where the run has them.
        for (family, colour) in [("EIM", RED_), ("MDN", BROWN)] {
            let c = curve(summary, family, colour, in_sweep(family), distance);
            if !c.points.is_empty() {
                curves.push(c);
            }
        }
        let levels: Vec<_> = [
            ("demonstrator (projected)", GREEN_),
            ("1-NN", GREY),
            ("10-NN", PURPLE),
            ("NFlow", TEAL),
        ]
        .into_iter()
        .filter_map(|(f, c)| level(summary, f, c, distance))
        .collect();
        let seeds = summary.iter().map(|s| s.seeds).max().unwrap_or(0);
        let what = if distance { "landing error" } else { "valid strikes" };
        Curves {
            title: format!("{what} against K (mean +- std, {})", seeds_text(seeds)),
            x_label: "components K".into(),
            y_label: if distance {
                "landing error of valid strikes (m)"
            } else {
                "valid strike rate (share of test contexts)"
            }
            .into(),
            x_values: cfg.components.iter().map(|&k| k as f64).collect(),
            y_range: y_range(&curves, &levels, distance),
            curves,
            levels,
            marker: None,
        }
    });
    write(dir, "components", (700, 400), &panels[..])
}

/// Fig. 4: ML-Cur with [`N_EFF_SWEEP_COMPONENTS`] components against n_eff, with N / K marked.
fn against_n_eff(dir: &Path, cfg: &TableTennisConfig, summary: &[Summary]) -> anyhow::Result<()> {
    let asked = |s: &Summary| -> Option<f64> {
        let n = s.method.strip_prefix(&format!("ML-Cur K={N_EFF_SWEEP_COMPONENTS} n_eff="))?;
        n.parse::<f64>().ok()
    };
    let line = cfg.n_train as f64 / N_EFF_SWEEP_COMPONENTS as f64;
    let panels = [false, true].map(|distance| {
        let curves = vec![curve(
            summary,
            &format!("ML-Cur, K = {N_EFF_SWEEP_COMPONENTS}"),
            BLUE_,
            asked,
            distance,
        )];
        let seeds = summary.iter().map(|s| s.seeds).max().unwrap_or(0);
        let what = if distance { "landing error" } else { "valid strikes" };
        Curves {
            title: format!(
                "{what} against n_eff, ML-Cur K = {N_EFF_SWEEP_COMPONENTS} ({})",
                seeds_text(seeds)
            ),
            x_label: "minimum effective samples n_eff".into(),
            y_label: if distance {
                "landing error of valid strikes (m)"
            } else {
                "valid strike rate (share of test contexts)"
            }
            .into(),
            x_values: cfg.n_eff_sweep.iter().map(|&n| n as f64).collect(),
            y_range: y_range(&curves, &[], distance),
            curves,
            levels: Vec::new(),
            marker: Some((format!("K x n_eff = N ({line:.0})"), line)),
        }
    });
    write(dir, "n-eff", (640, 400), &panels[..])
}

/// One top view: the strikes of one model at the test contexts.
struct TopView {
    targets: Vec<[f64; 2]>,
    strikes: Vec<(bool, Option<[f64; 2]>)>,
    paths: Vec<Vec<(f64, f64)>>,
    name: String,
}

impl Panel for TopView {
    fn draw<DB: DrawingBackend>(&self, area: &Area<'_, DB>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        plotting(area.fill(&WHITE))?;
        let mut chart = plotting(
            ChartBuilder::on(area)
                .margin(12)
                .caption(self.name.as_str(), ("sans-serif", 16))
                .x_label_area_size(40)
                .y_label_area_size(50)
                .build_cartesian_2d(-1.6f64..1.6, -1.0f64..1.8),
        )?;
        plotting(
            chart
                .configure_mesh()
                .x_desc("x (m), opponent's side x < 0")
                .y_desc("y (m)")
                .label_style(("sans-serif", 12))
                .axis_desc_style(("sans-serif", 14))
                .light_line_style(WHITE)
                .draw(),
        )?;
        let table = RGBColor(200, 225, 245);
        plotting(chart.draw_series([Rectangle::new(
            [(TABLE_X[0], TABLE_Y[0]), (TABLE_X[1], TABLE_Y[1])],
            table.filled(),
        )]))?;
        plotting(chart.draw_series([PathElement::new(
            [(0.0, TABLE_Y[0] - 0.05), (0.0, TABLE_Y[1] + 0.05)],
            BLACK.stroke_width(2),
        )]))?
        .label("net")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(2)));
        let path_style = GREY.mix(0.6).stroke_width(1);
        plotting(
            chart.draw_series(self.paths.iter().map(|p| PathElement::new(p.clone(), path_style))),
        )?
        .label(format!(
            "ball path ({} of the first {PATHS} contexts ran)",
            self.paths.iter().filter(|p| !p.is_empty()).count()
        ))
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], path_style));
        plotting(chart.draw_series(
            self.targets.iter().map(|t| Cross::new((t[0], t[1]), 3, BLACK.mix(0.6))),
        ))?
        .label("target")
        .legend(|(x, y)| Cross::new((x, y), 3, BLACK.mix(0.6)));
        let landed =
            |valid: bool| self.strikes.iter().filter(move |s| s.0 == valid).filter_map(|s| s.1);
        plotting(
            chart.draw_series(landed(true).map(|p| Circle::new((p[0], p[1]), 3, GREEN_.filled()))),
        )?
        .label("valid landing")
        .legend(|(x, y)| Circle::new((x, y), 3, GREEN_.filled()));
        plotting(
            chart.draw_series(landed(false).map(|p| Circle::new((p[0], p[1]), 3, RED.filled()))),
        )?
        .label("invalid landing")
        .legend(|(x, y)| Circle::new((x, y), 3, RED.filled()));
        legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        Ok(())
    }
}

/// Ball paths drawn per panel.
const PATHS: usize = 12;

/// The top view of EM and ML-Cur at K = 2 and K = 20 (or the counts of the run nearest them).
fn landings(
    dir: &Path,
    scene: &Scene,
    cfg: &TableTennisConfig,
    first: &SeedRun,
) -> anyhow::Result<()> {
    let nearest = |want: usize| cfg.components.iter().copied().min_by_key(|k| k.abs_diff(want));
    let mut ks: Vec<usize> = [2, 20].into_iter().filter_map(nearest).collect();
    ks.dedup();
    let mut views = Vec::new();
    for k in ks {
        for (method, bytes) in &first.models {
            let mixture = matches!(method.family(), "EM" | "ML-Cur");
            if method.components() != k || !method.in_component_sweep() || !mixture {
                continue;
            }
            let played = strikes_with_paths(scene, k, bytes, &first.test, PATHS)?;
            let valid = played.iter().filter(|(s, _)| s.valid).count();
            views.push(TopView {
                targets: first.test.iter().map(|c| [c[2], c[3]]).collect(),
                strikes: played
                    .iter()
                    .map(|(s, _)| (s.valid, s.landing.map(|p| [p[0], p[1]])))
                    .collect(),
                paths: played
                    .iter()
                    .map(|(_, p)| p.iter().map(|b| (b[0], b[1])).collect())
                    .collect(),
                name: format!("{}: {valid} of {} valid", method.label(), first.test.len()),
            });
        }
    }
    if views.is_empty() {
        return Ok(());
    }
    write(dir, "landings", (440, 340), &views[..])
}

/// Panels of context Gaussians, each in one plane of the context, over the training contexts.
struct Gaussians<'a> {
    first: &'a SeedRun,
    /// (title, Gaussians, plane) per panel.
    panels: Vec<(String, Vec<ContextGaussian>, usize)>,
}

/// The two planes of the 4-D context: the ball's launch and the target.
const PLANES: [(usize, usize, &str); 2] = [(0, 1, "launch"), (2, 3, "target")];

impl Picture for Gaussians<'_> {
    fn panels(&self) -> usize {
        self.panels.len()
    }

    fn draw<DB: DrawingBackend>(&self, index: usize, area: &Area<'_, DB>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        let (title, gaussians, plane) = &self.panels[index];
        let (a, b, plane) = PLANES[*plane];
        plotting(area.fill(&WHITE))?;
        let pad = 0.15;
        let mut chart = plotting(
            ChartBuilder::on(area)
                .margin(12)
                .caption(title.as_str(), ("sans-serif", 16))
                .x_label_area_size(40)
                .y_label_area_size(50)
                .build_cartesian_2d(
                    CONTEXT_LOW[a] - pad..CONTEXT_HIGH[a] + pad,
                    CONTEXT_LOW[b] - pad..CONTEXT_HIGH[b] + pad,
                ),
        )?;
        plotting(
            chart
                .configure_mesh()
                .x_desc(format!("{plane} x (m)"))
                .y_desc(format!("{plane} y (m)"))
                .label_style(("sans-serif", 12))
                .axis_desc_style(("sans-serif", 14))
                .light_line_style(WHITE)
                .draw(),
        )?;
        for (stroke, colour, name) in [
            (Stroke::Forehand, ORANGE, "forehand demonstration"),
            (Stroke::Backhand, BLUE_, "backhand demonstration"),
        ] {
            let points = self.first.train.iter().filter(|d| d.stroke == stroke);
            plotting(chart.draw_series(points.map(|d| {
                Circle::new((d.context[a], d.context[b]), 2, colour.mix(0.45).filled())
            })))?
            .label(name)
            .legend(move |(x, y)| Circle::new((x, y), 3, colour.filled()));
        }
        let rings = gaussians.iter().enumerate().map(|(o, (_, mean, cov))| {
            let ring = ellipse([mean[a], mean[b]], [cov[a][a], cov[a][b], cov[b][b]]);
            PathElement::new(ring, PALETTE[o % PALETTE.len()].stroke_width(2))
        });
        plotting(chart.draw_series(rings))?
            .label("component's context Gaussian (2 std)")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], PALETTE[0].stroke_width(2)));
        plotting(chart.draw_series(gaussians.iter().enumerate().map(|(o, (_, mean, _))| {
            Circle::new((mean[a], mean[b]), 4, PALETTE[o % PALETTE.len()].filled())
        })))?;
        legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        Ok(())
    }
}

/// The component count of the context pictures: the run's nearest 6.
fn gaussian_components(cfg: &TableTennisConfig) -> Option<usize> {
    cfg.components.iter().copied().min_by_key(|k| k.abs_diff(6))
}

/// ML-Cur's context Gaussians over the training contexts, in both planes.
fn contexts(dir: &Path, cfg: &TableTennisConfig, first: &SeedRun) -> anyhow::Result<()> {
    let Some(k) = gaussian_components(cfg) else { return Ok(()) };
    let method = first
        .models
        .iter()
        .find(|(m, _)| m.components() == k && m.family() == "ML-Cur" && m.in_component_sweep());
    let Some((method, bytes)) = method else { return Ok(()) };
    let gaussians = context_gaussians(k, bytes)?;
    let panels = (0..PLANES.len())
        .map(|p| (format!("{}: {} plane", method.label(), PLANES[p].2), gaussians.clone(), p))
        .collect();
    write(dir, "contexts", (460, 420), &Gaussians { first, panels })
}

/// Iteration limits of the curricula picture.
const ITERATIONS: [usize; 4] = [1, 3, 10, 50];

/// ML-Cur's context Gaussians in the launch plane as the iterations go (the paper's Fig. 7).
fn curricula_picture(
    dir: &Path,
    scene: &Scene,
    cfg: &TableTennisConfig,
    first: &SeedRun,
) -> anyhow::Result<()> {
    let Some(k) = gaussian_components(cfg) else { return Ok(()) };
    let panels = curricula(scene, cfg, first, k, &ITERATIONS)?
        .into_iter()
        .map(|(t, g)| {
            (format!("ML-Cur K={k}, after {t} iteration{}", if t == 1 { "" } else { "s" }), g, 0)
        })
        .collect();
    write(dir, "curricula", (420, 400), &Gaussians { first, panels })
}

/// Every picture the run's configuration allows, into `dir`.
pub fn all(
    dir: &Path,
    scene: &Scene,
    cfg: &TableTennisConfig,
    first: &SeedRun,
    summary: &[Summary],
) -> anyhow::Result<()> {
    figures(dir, cfg, summary)?;
    landings(dir, scene, cfg, first)?;
    contexts(dir, cfg, first)?;
    curricula_picture(dir, scene, cfg, first)
}

/// The figures of the seeds' averages (Figs. 3 and 4), where the run has their sweeps.
pub fn figures(dir: &Path, cfg: &TableTennisConfig, summary: &[Summary]) -> anyhow::Result<()> {
    if cfg.components.len() >= 2 {
        against_components(dir, cfg, summary)?;
    }
    if cfg.n_eff_sweep.len() >= 2 {
        against_n_eff(dir, cfg, summary)?;
    }
    Ok(())
}
