//! Predictions for many scenarios of one law: the linearised loops built once, then
//! each scenario's delay and noise evaluated on them (what `hilbench sweep` adds to each
//! row of sweep.csv).

use crate::arm_loop::arm_loop;
use crate::linear::Linear;
use crate::margins::rho;
use crate::report::{
    expected_cost, frozen_points, frozen_test_inconclusive, has_random_delays, noise, nominal_delay_s, policy,
};
use crate::sampled::Loop;
use hil_common::scenario::{Law, Scenario, ScenarioError};
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// The loops of one law at the frozen points of a base scenario, and the predictions
/// made so far (by the scenario's delays and noise: the seed does not enter).
#[derive(Debug)]
pub struct Predictor {
    loops: Vec<Loop>,
    /// The point whose loop is nearest to instability at one tick of delay: the cost
    /// is computed there.
    worst: usize,
    made: Mutex<HashMap<String, Arc<OnceLock<Prediction>>>>,
    /// Random delays are drawn with the base scenario's seed: a prediction does not
    /// depend on which row asked first.
    seed: u64,
    /// Why the frozen-time test cannot decide this law's loop on this arm and motion
    /// ([`crate::report::frozen_test_inconclusive`]): its predictions are then not to be
    /// made.
    pub inconclusive: Option<String>,
}

/// What the linear loop predicts for one scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// Stable at every frozen point (random delays: mean-square stable at the worst).
    pub stable: bool,
    /// The largest spectral radius over the frozen points at the constant delay.
    pub rho: f64,
    /// Predicted RMS velocity error (rad/s); NaN when not stable.
    pub rms_rad_s: f64,
}

impl Predictor {
    /// `base` gives the arm, gains, model error, velocity source, period and motion (a
    /// URDF arm's file is read: it can fail).
    pub fn new(base: &Scenario, law: Law) -> Result<Predictor, ScenarioError> {
        let h = base.timing.grid().period_s();
        let linear = Linear::of(base)?;
        let points = frozen_points(base);
        let lins: Vec<_> = points.iter().map(|p| linear.at(law, p)).collect();
        let loops: Vec<Loop> = lins.iter().map(|lin| arm_loop(lin, base.controller.velocity, h)).collect();
        let worst = (0..loops.len()).max_by(|&a, &b| rho(&loops[a], h).total_cmp(&rho(&loops[b], h))).unwrap_or(0);
        let inconclusive = frozen_test_inconclusive(&linear, law, &lins, &loops, &points);
        Ok(Predictor { loops, worst, made: Mutex::new(HashMap::new()), seed: base.seed, inconclusive })
    }

    /// The prediction for scenario `s` (the base's law and arm, its own delays and noise;
    /// random delays are drawn with the seed of the first scenario of its kind).
    pub fn at(&self, s: &Scenario) -> Prediction {
        // constant delays: the prediction depends on the effective delay and the noise
        // only (many delays act at the same tick)
        let n = noise(s);
        let key = if has_random_delays(s) {
            format!(
                "random {:?} {} {} {:?} {:?} {:?} {:?} {}",
                s.timing.actuation,
                s.timing.compute_time_us,
                s.timing.delay_ticks,
                s.link.sensor.netem,
                s.link.command.netem,
                s.link.compute.netem,
                n,
                s.timing.watchdog_ticks
            )
        } else {
            format!("constant {} {:?}", policy(s).effective_s(nominal_delay_s(s)).to_bits(), n)
        };
        // one computation per kind, however many workers ask for it at once
        let cell = match self.made.lock() {
            Ok(mut m) => m.entry(key).or_default().clone(),
            Err(_) => return self.predict(s),
        };
        *cell.get_or_init(|| self.predict(&Scenario { seed: self.seed, ..s.clone() }))
    }

    /// [`Predictor::at`] without the memory of earlier predictions.
    pub fn predict(&self, s: &Scenario) -> Prediction {
        let pol = policy(s);
        let eff = pol.effective_s(nominal_delay_s(s));
        let r = self.loops.iter().map(|lp| rho(lp, eff)).fold(0.0, f64::max);
        let (j, _) = expected_cost(s, &self.loops[self.worst], eff);
        // random delays: also mean-square stable at the worst point
        let stable = r < 1.0 && (j.is_some() || !has_random_delays(s));
        Prediction { stable, rho: r, rms_rad_s: if stable { j.map_or(f64::NAN, f64::sqrt) } else { f64::NAN } }
    }
}
