//! One control step: the controller, the physics substeps, the light logic.

use std::cell::Cell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::{Duration, Instant};

use super::*;

/// Where the last control step's wall time went ([`World::last_step_timings`]): measured, not
/// part of the state (nothing the world computes depends on it).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepTimings {
    /// The controller: the action turned into joint targets (IK for Cartesian actions) and
    /// set on the motors.
    pub controller: Duration,
    /// The physics substeps (rapier), with the joint servo and the finiteness check before
    /// each.
    pub physics: Duration,
    /// The button and switch logic.
    pub lights: Duration,
}

thread_local! {
    static IN_PHYSICS_STEP: Cell<bool> = const { Cell::new(false) };
}

/// Whether this thread is inside rapier's step right now. A program's panic hook can stay
/// quiet then: a panic there is caught and reported by `World::check_stable` as an unstable
/// state (the CLI does this).
pub fn in_physics_step() -> bool {
    IN_PHYSICS_STEP.with(Cell::get)
}

impl World {
    /// One 30 Hz control step: controller, `substeps` physics steps, then the light logic.
    ///
    /// A state gone non-finite stops the physics where it is, and so does a panic inside
    /// rapier (it asserts on NaN in its joint constraints, which a robot driven hard into the
    /// desk reaches within one step): the world stops stepping and `check_stable` says why.
    pub fn step(&mut self, action: &Action) {
        if self.engine_failure.is_some() {
            self.steps += 1;
            return;
        }
        let started = Instant::now();
        self.robot.apply(&mut self.phys, action);
        let controlled = Instant::now();
        let dt = self.scene.physics.timestep;
        for _ in 0..self.scene.physics.substeps {
            if !self.bodies_finite() {
                break;
            }
            self.robot.servo(&mut self.phys, dt);
            IN_PHYSICS_STEP.with(|f| f.set(true));
            let stepped = catch_unwind(AssertUnwindSafe(|| self.phys.step()));
            IN_PHYSICS_STEP.with(|f| f.set(false));
            if let Err(panic) = stepped {
                let message = panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_else(|| "unknown failure".into());
                self.engine_failure = Some(message);
                break;
            }
        }
        self.robot.finish_step(&self.phys, dt);
        let simulated = Instant::now();
        self.update_lights();
        self.steps += 1;
        self.timings = StepTimings {
            controller: controlled - started,
            physics: simulated - controlled,
            lights: simulated.elapsed(),
        };
    }

    /// Where the last control step's wall time went.
    pub fn last_step_timings(&self) -> StepTimings {
        self.timings
    }

    /// Whether every body's pose and velocity, and every articulation's joint coordinates
    /// and velocities, are finite numbers.
    pub(crate) fn bodies_finite(&self) -> bool {
        let bodies = self.phys.bodies.iter().all(|(_, b)| {
            b.position().translation.is_finite()
                && b.position().rotation.is_finite()
                && b.linvel().is_finite()
                && b.angvel().is_finite()
        });
        let joints = self.phys.multibody_joints.multibodies().all(|m| {
            m.generalized_velocity().iter().all(|v| v.is_finite())
                && m.links()
                    .all(|l| l.joint().coords().iter().all(|c| c.is_finite()))
        });
        bodies && joints
    }

    pub(crate) fn update_lights(&mut self) {
        let [_, _, button, switch] = self.part_positions();
        let [_, _, brange, srange] = self.desk.ranges;
        let pressed = button > 0.5 * (brange[0] + brange[1]);
        if pressed && !self.lights.button_was_pressed {
            self.lights.led = !self.lights.led;
        }
        self.lights.button_was_pressed = pressed;
        self.lights.bulb = switch > 0.5 * (srange[0] + srange[1]);
    }
}
