//! The ideal plant as the loops drive it: [`IdealWorld`] judges dual-differential drive from the region
//! H (it cannot slip); the physics plant judges it from its contacts.

use crate::model::WheelRole;
use crate::model::{Region, WHEEL_ROLES};
use crate::plant::{DriveLoss, DriveLossReason};
use crate::plant::{KinematicPlant, Plant, PlantError, PlantState, WheelContact};

/// The ideal plant with H checked after every advance: a hand whose patch leaves the sheet or a foot
/// whose patch touches it is a loss (the ideal plant never slips).
#[derive(Debug, Clone)]
pub(crate) struct IdealWorld {
    pub(crate) plant: KinematicPlant,
    pub(crate) region: Region,
    /// The loop's step on this plant (s): the plant's largest RK4 step.
    step_s: f64,
    first_loss: Option<DriveLoss>,
}

impl IdealWorld {
    /// `step_s` should be the plant's largest RK4 step (s).
    pub(crate) fn new(plant: KinematicPlant, region: Region, step_s: f64) -> Self {
        let mut w = Self {
            plant,
            region,
            step_s,
            first_loss: None,
        };
        w.first_loss = w.current_losses().first().copied();
        w
    }
}

impl Plant for IdealWorld {
    fn state(&self) -> PlantState {
        self.plant.state()
    }
    fn advance(&mut self, omega_cmd: &[f64; 4], duration: f64) -> Result<(), PlantError> {
        self.plant.advance(omega_cmd, duration)?;
        if self.first_loss.is_none() {
            self.first_loss = self.current_losses().first().copied();
        }
        Ok(())
    }
    fn advance_law(
        &mut self,
        law: &dyn Fn(f64, &PlantState) -> [f64; 4],
        duration: f64,
    ) -> Result<(), PlantError> {
        self.plant.advance_law(law, duration)?;
        if self.first_loss.is_none() {
            self.first_loss = self.current_losses().first().copied();
        }
        Ok(())
    }
    fn wheel_contacts(&self) -> Option<[WheelContact; 4]> {
        None
    }
    fn step_s(&self) -> f64 {
        self.step_s
    }
    fn current_losses(&self) -> Vec<DriveLoss> {
        losses_from_region(&self.region, &self.plant.state())
    }
    fn first_loss(&self) -> Option<DriveLoss> {
        self.first_loss
    }
}

/// The label of a loss reason in CSVs and reports.
pub(crate) fn loss_label(reason: &DriveLossReason) -> &'static str {
    match reason {
        DriveLossReason::HandOffPaper => "hand_off_paper",
        DriveLossReason::FootOnPaper => "foot_on_paper",
        DriveLossReason::HandSlip(_) => "hand_slip",
    }
}

/// The losses H implies for a state: a hand whose patch is not wholly on the sheet, a foot whose
/// patch touches it (the region's clearances).
pub(crate) fn losses_from_region(region: &Region, st: &PlantState) -> Vec<DriveLoss> {
    let cl = region.clearances(&st.shape());
    (0..4)
        .filter(|&i| cl[i] < 0.0)
        .map(|i| DriveLoss {
            time: st.time,
            wheel: i,
            reason: match WHEEL_ROLES[i] {
                WheelRole::Hand => DriveLossReason::HandOffPaper,
                WheelRole::Foot => DriveLossReason::FootOnPaper,
            },
        })
        .collect()
}
