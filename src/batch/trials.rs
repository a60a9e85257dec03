//! Trial runners: what one trial of a batch runs and measures.

use super::{Cell, TrialRunner};
use crate::model::wrap_angle;
use crate::scenario::Scenario;
use crate::sim::{run, Outcome};

/// The controller against its own ideal model (the §6.1 simulator): the reference a physical plant is
/// measured against.
pub struct IdealTrial;

impl TrialRunner for IdealTrial {
    fn metric_names(&self) -> Vec<String> {
        [
            "success",
            "duration_s",
            "switching_points",
            "bracket_repetitions",
            "max_position_deviation_m",
            "max_angle_deviation_rad",
            "start_goal_position_error_m",
            "start_goal_angle_error_rad",
            "steps_outside_h",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    }

    fn run(&self, sc: &Scenario, _seed: u64) -> Result<Vec<Cell>, String> {
        let (mut dev_p, mut dev_a) = (0.0f64, 0.0f64);
        let s = run(
            &mut sc.controller(),
            &mut sc.kinematic_plant(),
            &sc.region(),
            sc.max_duration(),
            |r| {
                dev_p = dev_p
                    .max(((r.x_p - r.x_p_target).powi(2) + (r.y_p - r.y_p_target).powi(2)).sqrt());
                dev_a = dev_a.max(wrap_angle(r.theta_p - r.theta_p_target).abs());
            },
        );
        if let Outcome::PlantFailed(e) = &s.outcome {
            return Err(e.to_string());
        }
        let goal = sc.path.paper_pose(1.0);
        let end = s.final_state.paper;
        Ok(vec![
            Cell::Bool(s.outcome == Outcome::Completed),
            Cell::Num(s.duration),
            Cell::Num(s.switching_points as f64),
            Cell::Num(s.repetitions as f64),
            Cell::Num(dev_p),
            Cell::Num(dev_a),
            Cell::Num((end.position() - goal.position()).norm()),
            Cell::Num(wrap_angle(end.theta - goal.theta).abs()),
            Cell::Num(s.steps_outside_h as f64),
        ])
    }
}

/// The trial a scenario asks for.
pub fn runner_for(_scenario: &Scenario) -> Box<dyn TrialRunner> {
    Box::new(IdealTrial)
}
