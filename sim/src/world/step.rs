//! One control step: the controller, the physics substeps, the light logic.

use super::*;

impl World {
    /// One 30 Hz control step: controller, `substeps` physics steps, then the light logic.
    pub fn step(&mut self, action: &Action) {
        self.robot.apply(&mut self.phys, action);
        for _ in 0..self.scene.physics.substeps {
            self.phys.step();
        }
        self.update_lights();
        self.steps += 1;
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
