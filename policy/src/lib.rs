//! playtable's policy interface and built-in policies.
//!
//! A policy maps CALVIN's `reset()` / `step(obs, instruction)` onto Rust: it receives the
//! observation vectors and the instruction and returns one of the four action forms.

use playtable_sim::Action;

/// What a policy sees at one control step.
#[derive(Debug, Clone)]
pub struct Observation {
    /// CALVIN's 15-number robot state.
    pub robot_obs: [f32; 15],
    /// CALVIN's 24-number scene state (6 + 6 per block).
    pub scene_obs: Vec<f32>,
}

/// A policy, as CALVIN's evaluation calls it.
pub trait Policy: Send {
    /// Called before each subtask.
    fn reset(&mut self) {}
    /// The action for this step.
    fn step(&mut self, obs: &Observation, instruction: &str) -> Action;
}

/// Holds still with the gripper open.
#[derive(Debug, Default, Clone)]
pub struct Noop;

impl Policy for Noop {
    fn step(&mut self, _obs: &Observation, _instruction: &str) -> Action {
        Action::hold()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noop_holds() {
        let obs = Observation {
            robot_obs: [0.0; 15],
            scene_obs: vec![0.0; 24],
        };
        assert_eq!(Noop.step(&obs, "open the drawer"), Action::hold());
    }
}
