//! Evaluation shared by every task: a predictor answers each test context with a mode
//! prediction and a sample, the task scores each answer (distance to the goal, collision), and
//! the scores become a table row.

use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use serde::Serialize;

/// The task's verdict on one answer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Outcome {
    /// Distance of the end effector to the goal.
    pub distance: f64,
    /// Whether the answer collides (or is otherwise not executable).
    pub collided: bool,
    /// Whether the controller declined to move (its check found no safe answer): neither a
    /// collision nor a success.
    pub refused: bool,
}

impl Outcome {
    /// The controller did not move.
    pub const REFUSED: Outcome =
        Outcome { distance: f64::INFINITY, collided: false, refused: true };
}

/// Summary of many outcomes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Metrics {
    /// Number of test contexts.
    pub n: usize,
    /// Mean distance to the goal over all answers.
    pub mean_distance: f64,
    /// Median distance to the goal over all answers.
    pub median_distance: f64,
    /// Mean distance over the collision-free answers that moved (NaN if there are none).
    pub mean_distance_collision_free: f64,
    /// Share of answers that collide.
    pub collision_rate: f64,
    /// Share of contexts where the controller declined to move.
    pub refusal_rate: f64,
}

impl Metrics {
    /// Summarises `outcomes`; non-finite distances count as infinitely far, refusals too.
    pub fn from_outcomes(outcomes: &[Outcome]) -> Metrics {
        let n = outcomes.len();
        let mut d: Vec<f64> = outcomes
            .iter()
            .map(|o| if o.distance.is_finite() { o.distance } else { f64::INFINITY })
            .collect();
        d.sort_by(f64::total_cmp);
        let median = match n {
            0 => f64::NAN,
            _ if n % 2 == 1 => d[n / 2],
            _ => 0.5 * (d[n / 2 - 1] + d[n / 2]),
        };
        let free: Vec<f64> =
            outcomes.iter().filter(|o| !o.collided && !o.refused).map(|o| o.distance).collect();
        Metrics {
            n,
            mean_distance: d.iter().sum::<f64>() / n.max(1) as f64,
            median_distance: median,
            mean_distance_collision_free: if free.is_empty() {
                f64::NAN
            } else {
                free.iter().sum::<f64>() / free.len() as f64
            },
            collision_rate: outcomes.iter().filter(|o| o.collided).count() as f64 / n.max(1) as f64,
            refusal_rate: outcomes.iter().filter(|o| o.refused).count() as f64 / n.max(1) as f64,
        }
    }
}

/// Something that answers test contexts: a model, a baseline, or the demonstrations.
pub trait Predictor {
    /// The deterministic answer for test context `index`.
    fn mode(&mut self, index: usize, context: &[f64]) -> Vec<f64>;
    /// A random answer, if the predictor has any randomness.
    fn sample(&mut self, index: usize, context: &[f64], rng: &mut ChaCha8Rng) -> Option<Vec<f64>>;
}

/// One method's results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// Method name, e.g. "ML-Cur K=2".
    pub method: String,
    /// Scores of the mode predictions.
    pub mode: Metrics,
    /// Scores of one sample per context, if the method samples.
    pub sample: Option<Metrics>,
    /// Training time in seconds, for trained models.
    pub fit_seconds: Option<f64>,
}

/// Scores `predictor` on every context; the samples use `seed`.
pub fn evaluate(
    method: &str,
    predictor: &mut dyn Predictor,
    contexts: &[Vec<f64>],
    score: &dyn Fn(&[f64], &[f64]) -> Outcome,
    seed: u64,
) -> Row {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut modes = Vec::with_capacity(contexts.len());
    let mut samples = Vec::with_capacity(contexts.len());
    for (i, c) in contexts.iter().enumerate() {
        modes.push(score(c, &predictor.mode(i, c)));
        if let Some(s) = predictor.sample(i, c, &mut rng) {
            samples.push(score(c, &s));
        }
    }
    Row {
        method: method.to_string(),
        mode: Metrics::from_outcomes(&modes),
        sample: (!samples.is_empty()).then(|| Metrics::from_outcomes(&samples)),
        fit_seconds: None,
    }
}

/// The rows as an aligned text table (with a column of refusals if a method refuses).
pub fn table(rows: &[Row], unit: &str) -> String {
    let w = rows.iter().map(|r| r.method.len()).fold(22, usize::max);
    let refusals = rows.iter().any(|r| r.mode.refusal_rate > 0.0);
    let refused = |r: Option<&Row>| match (refusals, r) {
        (false, _) => String::new(),
        (true, None) => format!(" {:>8}", "refused"),
        (true, Some(r)) => format!(" {:>8.3}", r.mode.refusal_rate),
    };
    // A distance over answers that include refusals is infinite: shown as "-".
    let metres = |d: f64| if d.is_finite() { format!("{d:.4}") } else { "-".to_string() };
    let mut s = format!(
        "{:<w$}{} {:>10} {:>12} {:>12} {:>12} | {:>10} {:>12} | {:>8}\n",
        "method",
        refused(None),
        "collisions",
        format!("mean d ({unit})"),
        "median d",
        "d, no coll.",
        "collisions",
        "mean d",
        "fit (s)"
    );
    s.push_str(&format!(
        "{:<w$}{} {:^49} | {:^23} |\n",
        "",
        if refusals { " ".repeat(9) } else { String::new() },
        "mode prediction",
        "one sample per context"
    ));
    for r in rows {
        let (sc, sd) = r.sample.map_or(("-".to_string(), "-".to_string()), |m| {
            (format!("{:.3}", m.collision_rate), format!("{:.3}", m.mean_distance))
        });
        s.push_str(&format!(
            "{:<w$}{} {:>10.3} {:>12} {:>12} {:>12} | {:>10} {:>12} | {:>8}\n",
            r.method,
            refused(Some(r)),
            r.mode.collision_rate,
            metres(r.mode.mean_distance),
            metres(r.mode.median_distance),
            metres(r.mode.mean_distance_collision_free),
            sc,
            sd,
            r.fit_seconds.map_or("-".to_string(), |t| format!("{t:.3}"))
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_summarise_outcomes() {
        let o = |distance, collided| Outcome { distance, collided, refused: false };
        let m = Metrics::from_outcomes(&[
            o(1.0, false),
            o(3.0, true),
            o(2.0, false),
            o(f64::NAN, true),
            Outcome::REFUSED,
        ]);
        assert_eq!(m.n, 5);
        assert_eq!(m.collision_rate, 0.4);
        assert_eq!(m.refusal_rate, 0.2);
        assert_eq!(m.median_distance, 3.0);
        assert_eq!(m.mean_distance, f64::INFINITY);
        assert_eq!(m.mean_distance_collision_free, 1.5);
    }
}

/// Mean and standard deviation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    /// Mean over seeds.
    pub mean: f64,
    /// Standard deviation over seeds.
    pub std: f64,
}

/// Mean and (population) standard deviation of `v`.
pub fn spread(v: &[f64]) -> Spread {
    let n = v.len().max(1) as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    Spread { mean, std: var.sqrt() }
}
