//! The value checks of a scene: every number within the magnitude it may have, and the
//! relations between fields (ranges ordered, lengths matching, names present).

use crate::scene::*;

/// IK iterations per control step at most: more would stall every step, never converge
/// further (pybullet's default is 20).
const MAX_IK_ITERATIONS: u32 = 1000;

impl Scene {
    /// Every number of the scene with the magnitude it may have: (field, values, limit, what).
    /// Huge or non-finite values turn into NaN inside the physics, so they are refused here.
    fn numbers(&self) -> Vec<(String, Vec<f32>, f32, &'static str)> {
        const M: f32 = 100.0; // metres: the world is a room, not a planet
        const ANGLE: f32 = 10.0; // radians
        const HIGH: f32 = 1e7; // gains, forces, frequencies
        let (r, c, d, p) = (&self.robot, &self.robot.control, &self.desk, &self.physics);
        let mut v: Vec<(String, Vec<f32>, f32, &'static str)> = vec![
            ("physics.gravity".into(), p.gravity.to_vec(), 1000.0, "m/s²"),
            (
                "physics.length_unit".into(),
                vec![p.length_unit],
                M,
                "metres",
            ),
            (
                "physics.contact_natural_frequency".into(),
                vec![p.contact_natural_frequency],
                HIGH,
                "Hz",
            ),
            (
                "physics.static_contact_natural_frequency".into(),
                vec![p.static_contact_natural_frequency],
                HIGH,
                "Hz",
            ),
            (
                "physics.contact_distance".into(),
                vec![p.contact_distance],
                1.0,
                "metres",
            ),
            (
                "robot.base_position".into(),
                r.base_position.to_vec(),
                M,
                "metres",
            ),
            ("robot.base_yaw".into(), vec![r.base_yaw], ANGLE, "radians"),
            (
                "robot.neutral_joints".into(),
                r.neutral_joints.to_vec(),
                ANGLE,
                "radians",
            ),
            (
                "robot.control.ik_lower".into(),
                c.ik_lower.to_vec(),
                ANGLE,
                "radians",
            ),
            (
                "robot.control.ik_upper".into(),
                c.ik_upper.to_vec(),
                ANGLE,
                "radians",
            ),
            (
                "robot.control.ik_rest_gain".into(),
                vec![c.ik_rest_gain],
                1.0,
                "a share per iteration",
            ),
            (
                "robot.control.ik_damping".into(),
                vec![c.ik_damping],
                HIGH,
                "a damping",
            ),
            (
                "robot.control.ik_residual".into(),
                vec![c.ik_residual],
                1.0,
                "metres",
            ),
            (
                "robot.control.max_rel_pos".into(),
                vec![c.max_rel_pos],
                1.0,
                "metres",
            ),
            (
                "robot.control.max_rel_orn".into(),
                vec![c.max_rel_orn],
                ANGLE,
                "radians",
            ),
            (
                "robot.control.servo_gain".into(),
                vec![c.servo_gain],
                1.0,
                "a share of the error",
            ),
            (
                "robot.control.servo_period".into(),
                vec![c.servo_period],
                1.0,
                "seconds",
            ),
            (
                "robot.control.arm_max_velocity".into(),
                vec![c.arm_max_velocity],
                HIGH,
                "rad/s",
            ),
            (
                "robot.control.finger_max_velocity".into(),
                vec![c.finger_max_velocity],
                HIGH,
                "m/s",
            ),
            (
                "robot.control.arm_damping".into(),
                vec![c.arm_damping],
                HIGH,
                "a gain",
            ),
            (
                "robot.control.arm_max_force".into(),
                vec![c.arm_max_force],
                HIGH,
                "N·m",
            ),
            (
                "robot.control.gripper_open_width".into(),
                vec![c.gripper_open_width],
                1.0,
                "metres",
            ),
            (
                "robot.control.gripper_open_force".into(),
                vec![c.gripper_open_force],
                HIGH,
                "newtons",
            ),
            (
                "robot.control.gripper_close_force".into(),
                vec![c.gripper_close_force],
                HIGH,
                "newtons",
            ),
            (
                "robot.control.friction".into(),
                vec![c.friction],
                100.0,
                "a coefficient",
            ),
            (
                "robot.control.finger_friction".into(),
                vec![c.finger_friction],
                100.0,
                "a coefficient",
            ),
            ("desk.position".into(), d.position.to_vec(), M, "metres"),
            (
                "desk.color".into(),
                d.color.to_vec(),
                1.0,
                "a colour in 0-1",
            ),
            (
                "desk.front_color".into(),
                d.front_color.to_vec(),
                1.0,
                "a colour in 0-1",
            ),
            (
                "desk.friction".into(),
                vec![d.friction],
                100.0,
                "a coefficient",
            ),
            (
                "desk.parts.brake_force".into(),
                vec![d.parts.brake_force],
                HIGH,
                "newtons",
            ),
            (
                "desk.parts.button_force".into(),
                vec![d.parts.button_force],
                HIGH,
                "newtons",
            ),
            (
                "desk.parts.button_stiffness".into(),
                vec![d.parts.button_stiffness],
                HIGH,
                "N/m",
            ),
            (
                "desk.parts.button_limit_stiffness".into(),
                vec![d.parts.button_limit_stiffness],
                HIGH,
                "N/m",
            ),
            (
                "desk.lights.led_on".into(),
                d.lights.led_on.to_vec(),
                1.0,
                "a colour in 0-1",
            ),
            (
                "desk.lights.bulb_on".into(),
                d.lights.bulb_on.to_vec(),
                1.0,
                "a colour in 0-1",
            ),
            (
                "desk.lights.off".into(),
                d.lights.off.to_vec(),
                1.0,
                "a colour in 0-1",
            ),
        ];
        for (i, b) in self.blocks.iter().enumerate() {
            v.push((
                format!("blocks[{i}].color"),
                b.color.to_vec(),
                1.0,
                "a colour in 0-1",
            ));
            v.push((format!("blocks[{i}].mass"), vec![b.mass], 1000.0, "kg"));
            v.push((
                format!("blocks[{i}].friction"),
                vec![b.friction],
                100.0,
                "a coefficient",
            ));
        }
        for (i, x) in self.distractors.iter().enumerate() {
            let f = |n: &str| format!("distractors[{i}].{n}");
            v.push((f("color"), x.color.to_vec(), 1.0, "a colour in 0-1"));
            v.push((f("position"), x.position.to_vec(), M, "metres"));
            v.push((f("yaw"), vec![x.yaw], ANGLE, "radians"));
            v.push((f("mass"), vec![x.mass], 1000.0, "kg"));
            v.push((f("friction"), vec![x.friction], 100.0, "a coefficient"));
        }
        if let Some(d) = self.variation.as_ref().and_then(|v| v.distractors.as_ref()) {
            let f = |n: &str| format!("variation.distractors.{n}");
            v.push((f("region.min"), d.region.min.to_vec(), M, "metres"));
            v.push((f("region.max"), d.region.max.to_vec(), M, "metres"));
            let colors: Vec<f32> = d.colors.iter().flatten().copied().collect();
            v.push((f("colors"), colors, 1.0, "a colour in 0-1"));
        }
        for (n, s) in &self.surfaces {
            v.push((format!("surfaces.{n}.min"), s.min.to_vec(), M, "metres"));
            v.push((format!("surfaces.{n}.max"), s.max.to_vec(), M, "metres"));
        }
        for (n, cam) in &self.cameras {
            for (f, x) in [("eye", cam.eye), ("target", cam.target), ("up", cam.up)] {
                if let Some(x) = x {
                    v.push((format!("cameras.{n}.{f}"), x.to_vec(), M, "metres"));
                }
            }
            v.push((format!("cameras.{n}.near"), vec![cam.near], M, "metres"));
            v.push((format!("cameras.{n}.far"), vec![cam.far], 1e4, "metres"));
        }
        if let Some(e) = &self.eval {
            v.push((
                "eval.tcp_position".into(),
                e.tcp_position.to_vec(),
                M,
                "metres",
            ));
            v.push((
                "eval.tcp_euler".into(),
                e.tcp_euler.to_vec(),
                ANGLE,
                "radians",
            ));
            v.push((
                "eval.gripper_width".into(),
                vec![e.gripper_width],
                1.0,
                "metres",
            ));
            v.push(("eval.joints".into(), e.joints.to_vec(), ANGLE, "radians"));
            v.push((
                "eval.slider_left".into(),
                e.slider_left.to_vec(),
                M,
                "metres",
            ));
            v.push((
                "eval.slider_right".into(),
                e.slider_right.to_vec(),
                M,
                "metres",
            ));
            v.push(("eval.table[0]".into(), e.table[0].to_vec(), M, "metres"));
            v.push(("eval.table[1]".into(), e.table[1].to_vec(), M, "metres"));
        }
        v
    }

    /// Values that parse but make no sense, as (field, message), all of them.
    pub(crate) fn value_problems(&self) -> Vec<(String, String)> {
        let mut out: Vec<(String, String)> = Vec::new();
        let mut bad = |field: &str, message: String| out.push((field.to_string(), message));
        for (field, values, limit, what) in self.numbers() {
            if let Some((i, v)) = values
                .iter()
                .enumerate()
                .find(|(_, v)| !(v.is_finite() && v.abs() <= limit))
            {
                let at = if values.len() > 1 {
                    format!("{field}[{i}]")
                } else {
                    field.clone()
                };
                bad(&at, format!("expected {what} within ±{limit}, got {v}"));
            }
        }
        let c = &self.robot.control;
        for (field, joints) in [
            ("robot.neutral_joints", Some(&self.robot.neutral_joints)),
            ("eval.joints", self.eval.as_ref().map(|e| &e.joints)),
        ] {
            let Some(joints) = joints else { continue };
            for (i, q) in joints.iter().enumerate() {
                if !(c.ik_lower[i]..=c.ik_upper[i]).contains(q) {
                    bad(
                        &format!("{field}[{i}]"),
                        format!(
                            "expected an angle within the joint's limits [{}, {}] (robot.control.ik_lower / ik_upper), got {q}",
                            c.ik_lower[i], c.ik_upper[i]
                        ),
                    );
                }
            }
        }
        let l = &self.lighting;
        if !(0.0..=1.0).contains(&l.ambient) {
            bad(
                "lighting.ambient",
                format!("expected a share in 0-1, got {}", l.ambient),
            );
        }
        if l.toward_light.iter().all(|c| *c == 0.0) {
            bad(
                "lighting.toward_light",
                "expected a non-zero direction".into(),
            );
        }
        if let Some(v) = &self.variation {
            for (field, value, max) in [
                ("variation.block_shade", v.block_shade, 0.5),
                ("variation.light_angle_deg", v.light_angle_deg, 90.0),
                ("variation.camera_shift", v.camera_shift, 0.1),
            ] {
                if !(0.0..=max).contains(&value) {
                    bad(field, format!("expected 0 to {max}, got {value}"));
                }
            }
            if let Some([lo, hi]) = v.ambient {
                if !(0.0 <= lo && lo <= hi && hi <= 1.0) {
                    bad(
                        "variation.ambient",
                        format!("expected [min, max] with 0 <= min <= max <= 1, got [{lo}, {hi}]"),
                    );
                }
            }
            if let Some([lo, hi]) = v.block_scale {
                if !(SCALE_MIN <= lo && lo <= hi && hi <= SCALE_MAX) {
                    bad(
                        "variation.block_scale",
                        format!("expected [min, max] with {SCALE_MIN} <= min <= max <= {SCALE_MAX}, got [{lo}, {hi}]"),
                    );
                }
            }
            if let Some(d) = &v.distractors {
                let f = |n: &str| format!("variation.distractors.{n}");
                let [lo, hi] = d.count;
                if lo > hi || hi > MAX_DISTRACTORS {
                    bad(
                        &f("count"),
                        format!("expected [min, max] with min <= max <= {MAX_DISTRACTORS}, got [{lo}, {hi}]"),
                    );
                }
                if d.urdf.is_empty() {
                    bad(&f("urdf"), "expected at least one URDF file".into());
                }
                if d.colors.is_empty() {
                    bad(&f("colors"), "expected at least one colour".into());
                }
                if (0..3).any(|k| d.region.min[k] > d.region.max[k]) {
                    bad(
                        &f("region.min"),
                        "each component must be <= the same component of max".into(),
                    );
                }
                if !(d.clearance.is_finite() && (0.0..=1.0).contains(&d.clearance)) {
                    bad(
                        &f("clearance"),
                        format!("expected metres in 0-1, got {}", d.clearance),
                    );
                }
            }
            if v.desk_colors
                .iter()
                .flatten()
                .flatten()
                .any(|c| !(0.0..=1.0).contains(c))
            {
                bad("variation.desk_colors", "expected colours in 0-1".into());
            }
        }
        let p = &self.physics;
        if !(p.timestep.is_finite() && p.timestep > 0.0 && p.timestep <= 0.05) {
            bad(
                "physics.timestep",
                format!("expected seconds in (0, 0.05], got {}", p.timestep),
            );
        }
        if p.substeps == 0 || p.substeps > 1000 {
            bad(
                "physics.substeps",
                format!("expected 1..=1000, got {}", p.substeps),
            );
        }
        if !(p.length_unit.is_finite() && p.length_unit > 0.0) {
            bad("physics.length_unit", "expected a positive number".into());
        }
        if p.solver_iterations == 0 || p.solver_iterations > MAX_SOLVER_ITERATIONS {
            bad(
                "physics.solver_iterations",
                format!(
                    "expected 1..={MAX_SOLVER_ITERATIONS}, got {}",
                    p.solver_iterations
                ),
            );
        }
        if p.pgs_iterations == 0 || p.pgs_iterations > MAX_SOLVER_ITERATIONS {
            bad(
                "physics.pgs_iterations",
                format!(
                    "expected 1..={MAX_SOLVER_ITERATIONS}, got {}",
                    p.pgs_iterations
                ),
            );
        }
        let overshoot = self.robot.control.spring_overshoot;
        if !(overshoot.is_finite() && (0.5..=2.0).contains(&overshoot)) {
            bad(
                "robot.control.spring_overshoot",
                format!("expected a factor in 0.5..=2, got {overshoot}"),
            );
        }
        let period = self.robot.control.servo_period;
        if !(period.is_finite() && period > 0.0 && p.timestep / period <= 1000.0) {
            bad(
                "robot.control.servo_period",
                format!(
                    "expected a period > 0 s and at least 1/1000 of physics.timestep ({} s), got {period}",
                    p.timestep
                ),
            );
        }
        if !(p.contact_distance.is_finite() && p.contact_distance >= 0.0) {
            bad(
                "physics.contact_distance",
                "expected a distance >= 0".into(),
            );
        }
        let c = &self.robot.control;
        if c.arm_joints.len() != 7 {
            bad(
                "robot.control.arm_joints",
                format!("expected 7 joint names, got {}", c.arm_joints.len()),
            );
        }
        if c.ik_max_iterations > MAX_IK_ITERATIONS {
            bad(
                "robot.control.ik_max_iterations",
                format!(
                    "expected at most {MAX_IK_ITERATIONS} iterations per control step, got {}",
                    c.ik_max_iterations
                ),
            );
        }
        for i in 0..7 {
            if c.ik_lower[i] > c.ik_upper[i] {
                bad(
                    "robot.control.ik_lower",
                    format!("joint {i}: lower limit above upper limit"),
                );
            }
        }
        if self.blocks.is_empty() {
            bad("blocks", "expected at least one [[blocks]] entry".into());
        }
        for (i, b) in self.blocks.iter().enumerate() {
            if !(b.mass.is_finite() && b.mass > 0.0) {
                bad(
                    &format!("blocks[{i}].mass"),
                    format!("expected a positive mass in kg, got {}", b.mass),
                );
            }
            if self.blocks[..i].iter().any(|o| o.name == b.name) {
                bad(
                    &format!("blocks[{i}].name"),
                    format!("duplicate block name `{}`", b.name),
                );
            }
        }
        let scales = self
            .blocks
            .iter()
            .map(|b| b.scale)
            .enumerate()
            .map(|(i, s)| (format!("blocks[{i}].scale"), s))
            .chain(
                self.distractors
                    .iter()
                    .enumerate()
                    .map(|(i, d)| (format!("distractors[{i}].scale"), d.scale)),
            );
        for (field, s) in scales {
            if !(SCALE_MIN..=SCALE_MAX).contains(&s) {
                bad(
                    &field,
                    format!("expected a size factor in {SCALE_MIN}-{SCALE_MAX}, got {s}"),
                );
            }
        }
        if self.blocks.len() > MAX_BLOCKS {
            bad(
                "blocks",
                format!(
                    "expected at most {MAX_BLOCKS} [[blocks]] entries, got {}",
                    self.blocks.len()
                ),
            );
        }
        if self.distractors.len() > MAX_DISTRACTORS {
            bad(
                "distractors",
                format!(
                    "expected at most {MAX_DISTRACTORS} distractors, got {}",
                    self.distractors.len()
                ),
            );
        }
        for (i, d) in self.distractors.iter().enumerate() {
            if !(d.mass.is_finite() && d.mass > 0.0) {
                bad(
                    &format!("distractors[{i}].mass"),
                    format!("expected a positive mass in kg, got {}", d.mass),
                );
            }
            let clash = self.blocks.iter().any(|b| b.name == d.name)
                || self.distractors[..i].iter().any(|o| o.name == d.name);
            if clash {
                bad(
                    &format!("distractors[{i}].name"),
                    format!(
                        "the name `{}` is taken by a block or another distractor",
                        d.name
                    ),
                );
            }
        }
        for (name, s) in &self.surfaces {
            for k in 0..3 {
                if s.min[k] > s.max[k] {
                    bad(
                        &format!("surfaces.{name}.min"),
                        "each component must be <= the same component of max".into(),
                    );
                }
            }
        }
        for (name, cam) in &self.cameras {
            let field = |f: &str| format!("cameras.{name}.{f}");
            if cam.width == 0 || cam.height == 0 || cam.width > 4096 || cam.height > 4096 {
                bad(
                    &field("width"),
                    "expected width and height in 1..=4096".into(),
                );
            }
            if !(cam.fov_deg > 0.0 && cam.fov_deg < 180.0) {
                bad(
                    &field("fov_deg"),
                    format!("expected degrees in (0, 180), got {}", cam.fov_deg),
                );
            }
            if !(cam.near > 0.0 && cam.far > cam.near) {
                bad(&field("near"), "expected 0 < near < far".into());
            }
            let fixed = cam.eye.is_some() && cam.target.is_some() && cam.up.is_some();
            if fixed == cam.link.is_some() {
                bad(
                    &field("link"),
                    "expected either `link` or all of `eye`, `target`, `up`".into(),
                );
            }
            if let (Some(eye), Some(target), Some(up)) = (cam.eye, cam.target, cam.up) {
                // A camera needs a direction to look in and an up that is not along it.
                let d = [target[0] - eye[0], target[1] - eye[1], target[2] - eye[2]];
                let len = |v: [f32; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                let cross = [
                    d[1] * up[2] - d[2] * up[1],
                    d[2] * up[0] - d[0] * up[2],
                    d[0] * up[1] - d[1] * up[0],
                ];
                if len(d) < 1e-4 {
                    bad(
                        &field("target"),
                        "expected a target at least 0.1 mm from `eye` (the camera looks from eye to target)".into(),
                    );
                } else if len(cross) < 1e-3 * len(d) * len(up).max(1e-9) {
                    bad(
                        &field("up"),
                        "expected an `up` that is not along the viewing direction (eye to target) and not zero".into(),
                    );
                }
            }
        }
        out
    }
}
