//! The ranges of [`ControllerParams`] (each field's doc line gives its range and the reason).

use super::ControllerParams;
use crate::bounds::{self, ParamError};

/// Look-ahead and bracket rollouts run at every control step: at most this many model steps each.
pub(crate) const MAX_ROLLOUT_STEPS: f64 = 1e4;

impl ControllerParams {
    /// Each field within its range, and the rollouts short enough to run at every step.
    pub(crate) fn validate(&self) -> Result<(), ParamError> {
        bounds::range("alpha_gain", self.alpha_gain, 1e-2, 1e5, "rad/s per m")?;
        bounds::range("control_period_s", self.control_period_s, 1e-3, 10.0, "s")?;
        bounds::range("lookahead_step_s", self.lookahead_step_s, 1e-4, 1.0, "s")?;
        bounds::range(
            "lookahead_max_step_s",
            self.lookahead_max_step_s,
            1e-4,
            1.0,
            "s",
        )?;
        bounds::range(
            "lookahead_s",
            self.lookahead_s,
            self.lookahead_step_s,
            600.0,
            "s",
        )?;
        bounds::range("switch_length_m", self.switch_length_m, 0.0, 1.0, "m")?;
        bounds::range(
            "escape_clearance_m",
            self.escape_clearance_m,
            1e-6,
            1.0,
            "m",
        )?;
        bounds::range("bracket_dt_s", self.bracket_dt_s, 1e-3, 600.0, "s")?;
        bounds::range("end_margin_m", self.end_margin_m, 0.0, 1.0, "m")?;
        bounds::range(
            "end_margin_fraction",
            self.end_margin_fraction,
            0.0,
            0.5,
            "",
        )?;
        bounds::count("max_repetitions", self.max_repetitions.into(), 1, 10_000)?;
        bounds::count("probe_repetitions", self.probe_repetitions.into(), 0, 100)?;
        bounds::count(
            "no_progress_repetitions",
            self.no_progress_repetitions.into(),
            1,
            10_000,
        )?;
        bounds::count(
            "sequence_expansions",
            self.sequence_expansions.into(),
            1,
            100_000,
        )?;
        bounds::count(
            "replacement_expansions",
            self.replacement_expansions.into(),
            1,
            100_000,
        )?;
        bounds::count("pivot_expansions", self.pivot_expansions.into(), 1, 100_000)?;
        bounds::count("pivot_patience", self.pivot_patience.into(), 0, 100_000)?;
        bounds::count("pivot_goal_offsets", self.pivot_goal_offsets.into(), 1, 101)?;
        bounds::count(
            "pivot_fallback_goal_offsets",
            self.pivot_fallback_goal_offsets.into(),
            0,
            101,
        )?;
        bounds::count(
            "pivot_deep_expansions",
            self.pivot_deep_expansions.into(),
            0,
            100_000,
        )?;
        bounds::count(
            "pivot_deep_patience",
            self.pivot_deep_patience.into(),
            0,
            100_000,
        )?;
        bounds::range(
            "pivot_deep_cell_scale",
            self.pivot_deep_cell_scale,
            1.0,
            10.0,
            "",
        )?;
        bounds::count(
            "pivot_cycle_extreme_steps",
            self.pivot_cycle_extreme_steps.into(),
            0,
            20,
        )?;
        bounds::count(
            "pivot_shorten_joins",
            self.pivot_shorten_joins.into(),
            0,
            100_000,
        )?;
        bounds::range(
            "pivot_fallback_goal_step_deg",
            self.pivot_fallback_goal_step_deg,
            0.5,
            45.0,
            "deg",
        )?;
        for (k, (lo, hi, unit)) in [(1e-4, 0.05, "m"), (0.1, 30.0, "deg"), (0.05, 10.0, "s")]
            .into_iter()
            .enumerate()
        {
            bounds::range(
                &format!("pivot_cell[{k}]"),
                self.pivot_cell[k],
                lo,
                hi,
                unit,
            )?;
        }
        bounds::range(
            "pivot_goal_step_deg",
            self.pivot_goal_step_deg,
            0.5,
            45.0,
            "deg",
        )?;
        bounds::count(
            "pivot_cycle_repeats",
            self.pivot_cycle_repeats.into(),
            0,
            64,
        )?;
        bounds::range(
            "escape_plans_after",
            self.escape_plans_after,
            0.0,
            1.0,
            "of the escape's budget",
        )?;
        bounds::count(
            "pivot_partial_plans",
            self.pivot_partial_plans.into(),
            0,
            16,
        )?;
        if self.pivot_slide_rate_per_s != 0.0 {
            bounds::range(
                "pivot_slide_rate_per_s",
                self.pivot_slide_rate_per_s,
                0.01,
                18.0,
                "1/s",
            )?;
        }
        bounds::range(
            "pivot_slide_speed_m_s",
            self.pivot_slide_speed_m_s,
            1e-3,
            0.5,
            "m/s",
        )?;
        for (k, g) in self.feedback_gain.iter().enumerate() {
            bounds::range(&format!("feedback_gain[{k}]"), *g, 0.0, 100.0, "1/s")?;
        }
        for (field, span) in [
            ("lookahead_s", self.lookahead_s),
            ("bracket_dt_s", self.bracket_dt_s),
        ] {
            let steps = span / self.lookahead_step_s;
            if steps > MAX_ROLLOUT_STEPS {
                return Err(ParamError::new(
                    field,
                    span,
                    format!(
                        "is {steps:.0} look-ahead steps of {} s; at most {MAX_ROLLOUT_STEPS} run at every control step",
                        self.lookahead_step_s
                    ),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_pass_and_tiny_or_huge_values_are_named() {
        ControllerParams::default().validate().unwrap();
        let with = |f: fn(&mut ControllerParams)| {
            let mut p = ControllerParams::default();
            f(&mut p);
            p.validate().unwrap_err()
        };
        assert_eq!(
            with(|p| p.lookahead_step_s = 1e-300).field,
            "lookahead_step_s"
        );
        assert_eq!(
            with(|p| p.control_period_s = 1e-300).field,
            "control_period_s"
        );
        assert_eq!(with(|p| p.alpha_gain = f64::INFINITY).field, "alpha_gain");
        assert_eq!(with(|p| p.feedback_gain[2] = 1e9).field, "feedback_gain[2]");
        assert_eq!(with(|p| p.max_repetitions = 0).field, "max_repetitions");
        assert_eq!(
            with(|p| p.pivot_deep_expansions = 100_001).field,
            "pivot_deep_expansions"
        );
        assert_eq!(
            with(|p| p.pivot_deep_patience = 100_001).field,
            "pivot_deep_patience"
        );
        assert_eq!(
            with(|p| p.pivot_deep_cell_scale = 0.5).field,
            "pivot_deep_cell_scale"
        );
        assert_eq!(
            with(|p| p.pivot_deep_cell_scale = f64::NAN).field,
            "pivot_deep_cell_scale"
        );
        assert_eq!(
            with(|p| p.pivot_fallback_goal_offsets = 102).field,
            "pivot_fallback_goal_offsets"
        );
        assert_eq!(
            with(|p| p.pivot_fallback_goal_step_deg = f64::NAN).field,
            "pivot_fallback_goal_step_deg"
        );
        assert_eq!(
            with(|p| p.pivot_cycle_extreme_steps = 21).field,
            "pivot_cycle_extreme_steps"
        );
        assert_eq!(
            with(|p| p.pivot_shorten_joins = 100_001).field,
            "pivot_shorten_joins"
        );
        // Each bound alone holds, together they ask for 6e6 model steps at every control step.
        let e = with(|p| {
            p.lookahead_step_s = 1e-4;
            p.lookahead_s = 600.0;
        });
        assert!(
            e.field == "lookahead_s" && e.reason.contains("6000000 look-ahead steps"),
            "{e}"
        );
    }
}
