//! The scene file format (TOML): which assets make the world, where they stand, and the
//! numbers of the physics, the robot controller and the cameras. See `docs/scenes.md`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::bundled;
use crate::error::{Result, SimError};

/// Smallest and largest size factor of a block or distractor: outside it the blocks stop
/// fitting the gripper or the compartments.
pub const SCALE_MIN: f32 = 0.5;
/// See [`SCALE_MIN`].
pub const SCALE_MAX: f32 = 1.5;
/// Most distractors a scene (or one variation) may add.
pub const MAX_DISTRACTORS: usize = 8;

/// A parsed and validated scene.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Short name, e.g. `D`.
    pub name: String,
    /// One line of description.
    #[serde(default)]
    pub description: String,
    /// Physics settings.
    #[serde(default)]
    pub physics: PhysicsConfig,
    /// The robot.
    pub robot: RobotConfig,
    /// The desk with its articulated parts and lights.
    pub desk: DeskConfig,
    /// The movable blocks, in scene_obs order.
    pub blocks: Vec<BlockConfig>,
    /// Objects in the world that no task names and `scene_obs` does not list.
    #[serde(default)]
    pub distractors: Vec<DistractorConfig>,
    /// Sampling boxes for block placement, by name (`table`, `slider_left`, `slider_right`).
    pub surfaces: BTreeMap<String, SurfaceConfig>,
    /// Cameras by name (`static`, `gripper`).
    #[serde(default)]
    pub cameras: BTreeMap<String, CameraConfig>,
    /// Reset positions of the evaluation protocol (spec 6.5).
    #[serde(default)]
    pub eval: Option<EvalConfig>,
    /// The light of rendered images.
    #[serde(default)]
    pub lighting: LightingConfig,
    /// Seeded visual variation applied per chain by `eval --vary`.
    #[serde(default)]
    pub variation: Option<VariationConfig>,
    /// Where the scene came from; relative asset paths resolve against it.
    #[serde(skip)]
    pub source: SceneSource,
}

/// Where a scene (and so its assets) comes from.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum SceneSource {
    /// Compiled into the binary.
    #[default]
    Bundled,
    /// A file on disk; assets resolve relative to its folder, then fall back to bundled ones.
    File(PathBuf),
}

impl SceneSource {
    /// A path to name in messages.
    pub fn display_path(&self, bundled_name: &str) -> PathBuf {
        match self {
            SceneSource::Bundled => PathBuf::from(format!("<bundled>/scenes/{bundled_name}")),
            SceneSource::File(p) => p.clone(),
        }
    }
}

/// Physics settings (spec section 7, stack-measurements section 3).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    /// Physics time step in seconds.
    pub timestep: f32,
    /// Physics steps per control step.
    pub substeps: u32,
    /// Gravity vector in m/s².
    pub gravity: [f32; 3],
    /// rapier's length unit (scales tolerances); about 0.1 for 5 cm objects.
    pub length_unit: f32,
    /// Contact stiffness (natural frequency, Hz) between dynamic bodies.
    pub contact_natural_frequency: f32,
    /// Contact stiffness (Hz) against fixed bodies.
    pub static_contact_natural_frequency: f32,
    /// Solver iterations per physics step.
    pub solver_iterations: usize,
    /// Distance (m) under which two shapes count as touching in contact snapshots.
    pub contact_distance: f32,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            timestep: 1.0 / 240.0,
            substeps: 8,
            gravity: [0.0, 0.0, -9.8],
            length_unit: 0.1,
            contact_natural_frequency: 240.0,
            static_contact_natural_frequency: 480.0,
            solver_iterations: 4,
            contact_distance: 0.001,
        }
    }
}

/// The robot and its controller.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// URDF file of the arm and gripper.
    pub urdf: String,
    /// World position of the base link.
    pub base_position: [f32; 3],
    /// Yaw of the base (rad).
    #[serde(default)]
    pub base_yaw: f32,
    /// The 7 arm joint angles of the neutral pose.
    pub neutral_joints: [f32; 7],
    /// Controller and naming details; CALVIN's values by default.
    #[serde(default)]
    pub control: RobotControl,
}

/// Names and gains of the robot controller.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotControl {
    /// The 7 arm joints, base to tip.
    pub arm_joints: Vec<String>,
    /// The two finger joints (the second mirrors the first).
    pub finger_joints: [String; 2],
    /// The link the IK drives (a real body of the multibody).
    pub hand_link: String,
    /// The tool centre point link (may be a frame without a body).
    pub tcp_link: String,
    /// Lower arm joint limits the IK output is clipped to.
    pub ik_lower: [f32; 7],
    /// Upper arm joint limits the IK output is clipped to.
    pub ik_upper: [f32; 7],
    /// Share of the way toward the neutral joints the IK's null-space pull asks for on each
    /// control step (CALVIN's IK pulls toward them as pybullet's rest poses); 0 turns it off.
    pub ik_rest_gain: f32,
    /// Metres per unit of a relative position action.
    pub max_rel_pos: f32,
    /// Radians per unit of a relative orientation action.
    pub max_rel_orn: f32,
    /// Arm position-motor stiffness (acceleration-based, 1/s²).
    pub arm_stiffness: f32,
    /// Arm position-motor damping (1/s).
    pub arm_damping: f32,
    /// Arm motor force limit (N·m).
    pub arm_max_force: f32,
    /// Finger opening width commanded by "open" (m, both fingers together).
    pub gripper_open_width: f32,
    /// Finger motor force when opening (N).
    pub gripper_open_force: f32,
    /// Finger motor force when closing (N).
    pub gripper_close_force: f32,
    /// Friction of the robot links.
    pub friction: f32,
    /// Friction of the finger links.
    pub finger_friction: f32,
}

impl Default for RobotControl {
    fn default() -> Self {
        Self {
            arm_joints: (1..=7).map(|i| format!("panda_joint{i}")).collect(),
            finger_joints: ["panda_finger_joint1".into(), "panda_finger_joint2".into()],
            hand_link: "panda_hand".into(),
            tcp_link: "tcp".into(),
            ik_lower: [
                -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
            ],
            ik_upper: [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973],
            ik_rest_gain: 0.1,
            max_rel_pos: 0.02,
            max_rel_orn: 0.05,
            arm_stiffness: 2500.0,
            arm_damping: 100.0,
            arm_max_force: 200.0,
            gripper_open_width: 0.08,
            gripper_open_force: 2.0,
            gripper_close_force: 200.0,
            friction: 0.5,
            finger_friction: 1.0,
        }
    }
}

/// The desk: a fixed URDF with articulated parts and lights.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeskConfig {
    /// URDF file.
    pub urdf: String,
    /// World position of the desk's base link.
    #[serde(default)]
    pub position: [f32; 3],
    /// Colour of the desk body and shelf (RGB 0-1).
    pub color: [f32; 3],
    /// Colour of the drawer and door (RGB 0-1).
    pub front_color: [f32; 3],
    /// Friction of every desk collider.
    #[serde(default = "default_desk_friction")]
    pub friction: f32,
    /// Joint names and behaviour; CALVIN's by default.
    #[serde(default)]
    pub parts: DeskParts,
    /// Light links and colours; CALVIN's by default.
    #[serde(default)]
    pub lights: LightsConfig,
}

fn default_desk_friction() -> f32 {
    0.5
}

/// The articulated parts of the desk.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DeskParts {
    /// Sliding door joint (scene_obs[0]).
    pub door_joint: String,
    /// Drawer joint (scene_obs[1]).
    pub drawer_joint: String,
    /// Button joint (scene_obs[2]).
    pub button_joint: String,
    /// Switch joint (scene_obs[3]).
    pub switch_joint: String,
    /// Force (N) with which door, drawer and switch resist motion (a velocity-motor brake).
    pub brake_force: f32,
    /// Spring-return force limit (N) of the button.
    pub button_force: f32,
    /// Spring stiffness of the button (N/m) before the force limit.
    pub button_stiffness: f32,
    /// Link names for contact reports (the desk top, the shelf, the drawer).
    pub links: Vec<String>,
}

impl Default for DeskParts {
    fn default() -> Self {
        Self {
            door_joint: "base__slide".into(),
            drawer_joint: "base__drawer".into(),
            button_joint: "base__button".into(),
            switch_joint: "base__switch".into(),
            brake_force: 4.0,
            button_force: 4.0,
            button_stiffness: 2000.0,
            links: Vec::new(),
        }
    }
}

/// The two lights.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LightsConfig {
    /// LED link (toggled by the button).
    pub led_link: String,
    /// Bulb link (on while the switch is above its midpoint).
    pub bulb_link: String,
    /// LED colour when on.
    pub led_on: [f32; 3],
    /// Bulb colour when on.
    pub bulb_on: [f32; 3],
    /// Colour of either light when off.
    pub off: [f32; 3],
}

impl Default for LightsConfig {
    fn default() -> Self {
        Self {
            led_link: "led_link".into(),
            bulb_link: "light_link".into(),
            led_on: [0.0, 1.0, 0.0],
            bulb_on: [1.0, 1.0, 0.0],
            off: [1.0, 1.0, 1.0],
        }
    }
}

/// One movable block.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlockConfig {
    /// `red`, `blue`, `pink`, ...
    pub name: String,
    /// URDF file (a single box link).
    pub urdf: String,
    /// RGB colour 0-1.
    pub color: [f32; 3],
    /// Mass (kg).
    #[serde(default = "default_block_mass")]
    pub mass: f32,
    /// Friction coefficient.
    #[serde(default = "default_block_friction")]
    pub friction: f32,
    /// Size factor on the URDF's box, all three axes (0.5-1.5).
    #[serde(default = "default_scale")]
    pub scale: f32,
}

/// A movable object that is not one of the task blocks: it collides, is drawn and is recorded,
/// but no task names it and `scene_obs` does not contain it. Every reset puts it back at
/// `position`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DistractorConfig {
    /// A name of its own (not a block's), used in recordings as `distractor/NAME`.
    pub name: String,
    /// URDF file (a single box link, like a block's).
    pub urdf: String,
    /// RGB colour 0-1.
    pub color: [f32; 3],
    /// Centre position at every reset (m).
    pub position: [f32; 3],
    /// Yaw at every reset (rad).
    #[serde(default)]
    pub yaw: f32,
    /// Mass (kg).
    #[serde(default = "default_block_mass")]
    pub mass: f32,
    /// Friction coefficient.
    #[serde(default = "default_block_friction")]
    pub friction: f32,
    /// Size factor on the URDF's box (0.5-1.5).
    #[serde(default = "default_scale")]
    pub scale: f32,
}

fn default_scale() -> f32 {
    1.0
}
fn default_block_mass() -> f32 {
    1.0
}
fn default_block_friction() -> f32 {
    0.7
}

/// An axis-aligned sampling box for block centres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceConfig {
    /// Minimum corner.
    pub min: [f32; 3],
    /// Maximum corner.
    pub max: [f32; 3],
}

/// Where the evaluation protocol puts things at the start of a chain (spec 6.5).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalConfig {
    /// TCP position of the reset vector (informational, as in CALVIN).
    pub tcp_position: [f32; 3],
    /// TCP Euler angles of the reset vector (informational).
    pub tcp_euler: [f32; 3],
    /// Gripper opening width.
    pub gripper_width: f32,
    /// Arm joints.
    pub joints: [f32; 7],
    /// Block centre in the left compartment.
    pub slider_left: [f32; 3],
    /// Block centre in the right compartment.
    pub slider_right: [f32; 3],
    /// The two desk-top slots, shuffled per state.
    pub table: [[f32; 3]; 2],
}

/// The light of rendered images: one directional light plus ambient.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LightingConfig {
    /// Direction toward the light, world frame.
    pub toward_light: [f32; 3],
    /// Share of ambient light, 0-1.
    pub ambient: f32,
}

impl Default for LightingConfig {
    /// The renderer's default: from above, in front of and to the right of the robot.
    fn default() -> Self {
        LightingConfig {
            toward_light: [0.4, -0.5, 1.0],
            ambient: 0.45,
        }
    }
}

/// Seeded variation, for robustness evaluation. Colours, light and camera poses change only
/// what the cameras see; block sizes and distractors change the physics too. The task checks
/// are the same in every variation.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VariationConfig {
    /// Each block's colour is scaled by one factor in [1 - s, 1 + s] (then clamped to 0-1), so
    /// its hue, and the instructions that name it, stay true. 0 to 0.5.
    pub block_shade: f32,
    /// Desk colours to draw from, each `[body, front]` (RGB 0-1); empty keeps the scene's.
    pub desk_colors: Vec<[[f32; 3]; 2]>,
    /// The light direction turns by up to this many degrees about a random axis. 0 to 90.
    pub light_angle_deg: f32,
    /// The ambient share is drawn from `[min, max]` (0-1); absent keeps the scene's.
    pub ambient: Option<[f32; 2]>,
    /// Fixed cameras' eye and target move by up to this many metres along each axis. 0 to 0.1.
    pub camera_shift: f32,
    /// Each block's `scale` is multiplied by a factor drawn from `[min, max]`; absent keeps
    /// the sizes.
    pub block_scale: Option<[f32; 2]>,
    /// Extra distractor objects drawn per seed; absent adds none.
    pub distractors: Option<DistractorVariation>,
}

/// How `[variation]` adds distractors: how many, what they look like and where they may stand.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DistractorVariation {
    /// How many, drawn from `[min, max]` (at most 8).
    pub count: [usize; 2],
    /// URDF files to draw from (single-box links).
    pub urdf: Vec<String>,
    /// Colours to draw from (RGB 0-1); keep them apart from the block colours the
    /// instructions name.
    pub colors: Vec<[f32; 3]>,
    /// Where centres are drawn (an axis-aligned box, like a surface).
    pub region: SurfaceConfig,
    /// Least distance (m, in the desk plane) from every evaluation position and from other
    /// distractors; a distractor with no such spot after 100 draws is left out.
    #[serde(default = "default_clearance")]
    pub clearance: f32,
}

fn default_clearance() -> f32 {
    0.09
}

/// A camera.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Vertical field of view (degrees).
    pub fov_deg: f32,
    /// Near plane (m).
    pub near: f32,
    /// Far plane (m).
    pub far: f32,
    /// Eye position, for a fixed camera.
    #[serde(default)]
    pub eye: Option<[f32; 3]>,
    /// Look-at target, for a fixed camera.
    #[serde(default)]
    pub target: Option<[f32; 3]>,
    /// Up hint, for a fixed camera.
    #[serde(default)]
    pub up: Option<[f32; 3]>,
    /// Robot link the camera rides on (views along the link's +y, up along its -z).
    #[serde(default)]
    pub link: Option<String>,
}

impl Scene {
    /// Names of the bundled scenes.
    pub fn bundled_names() -> Vec<&'static str> {
        bundled::SCENES.iter().map(|(n, _, _)| *n).collect()
    }

    /// Resolves `spec` as a bundled scene name (`D`) or a path to a scene file.
    pub fn load(spec: &str) -> Result<Scene> {
        let path = Path::new(spec);
        if path.extension().is_some_and(|e| e == "toml") || path.exists() {
            return Scene::from_file(path);
        }
        match bundled::scene(spec) {
            Some((file, text)) => Scene::parse(text, SceneSource::Bundled, file),
            None => Err(SimError::UnknownScene {
                name: spec.to_string(),
                known: Scene::bundled_names().join(", "),
            }),
        }
    }

    /// Reads and validates a scene file.
    pub fn from_file(path: &Path) -> Result<Scene> {
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Scene::parse(&text, SceneSource::File(path.to_path_buf()), "")
    }

    /// Parses and validates scene text.
    /// Parses and validates scene text, with every check of `playtable validate` (assets,
    /// URDFs, names, geometry); fails listing every problem found.
    pub fn parse(text: &str, source: SceneSource, bundled_name: &str) -> Result<Scene> {
        match crate::validate::check_text(text, source, bundled_name, true) {
            (Some(scene), problems) if problems.is_empty() => Ok(scene),
            (_, problems) => Err(SimError::SceneInvalid(problems)),
        }
    }

    /// The scene as variation `seed` shows it (colours, light, fixed camera poses drawn from
    /// `[variation]`); the scene itself when it declares none. The same seed gives the same
    /// scene on every machine.
    pub fn varied(&self, seed: u64) -> Scene {
        use rand::{Rng, SeedableRng};
        let mut out = self.clone();
        let Some(v) = &self.variation else {
            return out;
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        // Draws in a fixed order: blocks, desk, light, cameras (by name).
        for b in &mut out.blocks {
            let f = if v.block_shade > 0.0 {
                rng.gen_range(1.0 - v.block_shade..=1.0 + v.block_shade)
            } else {
                1.0
            };
            b.color = b.color.map(|c| (c * f).clamp(0.0, 1.0));
        }
        if !v.desk_colors.is_empty() {
            let [body, front] = v.desk_colors[rng.gen_range(0..v.desk_colors.len())];
            out.desk.color = body;
            out.desk.front_color = front;
        }
        if v.light_angle_deg > 0.0 {
            let axis = rapier3d::math::Vector::new(
                rng.gen_range(-1.0f32..=1.0),
                rng.gen_range(-1.0f32..=1.0),
                rng.gen_range(-1.0f32..=1.0),
            );
            let angle = rng
                .gen_range(-v.light_angle_deg..=v.light_angle_deg)
                .to_radians();
            if let Some(axis) = axis.try_normalize() {
                let turn = rapier3d::math::Rotation::from_axis_angle(axis, angle);
                let l = rapier3d::math::Vector::from(out.lighting.toward_light);
                out.lighting.toward_light = (turn * l).to_array();
            }
        }
        if let Some([lo, hi]) = v.ambient {
            out.lighting.ambient = if hi > lo { rng.gen_range(lo..=hi) } else { lo };
        }
        if v.camera_shift > 0.0 {
            let d = v.camera_shift;
            for cam in out.cameras.values_mut() {
                for p in [&mut cam.eye, &mut cam.target].into_iter().flatten() {
                    for c in p.iter_mut() {
                        *c += rng.gen_range(-d..=d);
                    }
                }
            }
        }
        if let Some([lo, hi]) = v.block_scale {
            for b in &mut out.blocks {
                b.scale *= if hi > lo { rng.gen_range(lo..=hi) } else { lo };
            }
        }
        if let Some(d) = &v.distractors {
            out.distractors.extend(self.draw_distractors(d, &mut rng));
        }
        out
    }

    /// Distractors for one variation: each centre drawn in the region until it keeps the
    /// clearance from the evaluation positions and the distractors placed so far.
    fn draw_distractors(
        &self,
        d: &DistractorVariation,
        rng: &mut impl rand::Rng,
    ) -> Vec<DistractorConfig> {
        let [lo, hi] = d.count;
        let n = if hi > lo { rng.gen_range(lo..=hi) } else { lo };
        let mut taken: Vec<[f32; 3]> = self.distractors.iter().map(|x| x.position).collect();
        if let Some(e) = &self.eval {
            taken.extend([e.table[0], e.table[1], e.slider_left, e.slider_right]);
        }
        let mut out = Vec::new();
        for k in 0..n {
            let urdf = d.urdf[rng.gen_range(0..d.urdf.len())].clone();
            let color = d.colors[rng.gen_range(0..d.colors.len())];
            let yaw = rng.gen_range(-std::f32::consts::PI..=std::f32::consts::PI);
            let r = &d.region;
            for _ in 0..100 {
                let p = [0, 1, 2].map(|i| {
                    if r.max[i] > r.min[i] {
                        rng.gen_range(r.min[i]..=r.max[i])
                    } else {
                        r.min[i]
                    }
                });
                let clear = taken
                    .iter()
                    .all(|q| (p[0] - q[0]).hypot(p[1] - q[1]) >= d.clearance);
                if clear {
                    taken.push(p);
                    out.push(DistractorConfig {
                        name: format!("varied{k}"),
                        urdf,
                        color,
                        position: p,
                        yaw,
                        mass: default_block_mass(),
                        friction: default_block_friction(),
                        scale: 1.0,
                    });
                    break;
                }
            }
        }
        out
    }

    /// Seconds of simulated time per control step.
    pub fn control_period(&self) -> f64 {
        self.physics.timestep as f64 * self.physics.substeps as f64
    }

    /// The path used in messages about this scene.
    pub fn path(&self) -> PathBuf {
        self.source
            .display_path(&format!("calvin_{}.toml", self.name))
    }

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
                "a share per control step",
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
                "robot.control.arm_stiffness".into(),
                vec![c.arm_stiffness],
                HIGH,
                "a gain",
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
        if p.solver_iterations == 0 {
            bad("physics.solver_iterations", "expected at least 1".into());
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
        }
        out
    }

    /// Reads an asset the scene names: next to a file scene first, then the bundled assets.
    pub fn read_asset(&self, name: &str) -> Result<(PathBuf, String)> {
        if let SceneSource::File(scene_path) = &self.source {
            let dir = scene_path.parent().unwrap_or(Path::new("."));
            for candidate in [dir.join(name), dir.join("../assets").join(name)] {
                if candidate.is_file() {
                    let text =
                        std::fs::read_to_string(&candidate).map_err(|source| SimError::Io {
                            path: candidate.clone(),
                            source,
                        })?;
                    return Ok((candidate, text));
                }
            }
        }
        match bundled::asset(name) {
            Some(text) => Ok((PathBuf::from(format!("<bundled>/assets/{name}")), text.to_string())),
            None => Err(SimError::SceneValue {
                path: self.path(),
                field: "urdf".into(),
                message: format!("asset `{name}` not found next to the scene, in ../assets, or among the bundled assets"),
            }),
        }
    }

    /// FNV-1a of the scene's content, hex: its fields and every robot, desk and block asset
    /// it names. Recordings, resumed runs and merged shards compare it.
    pub fn content_hash(&self) -> Result<String> {
        let mut h = crate::hash::Fnv1a::default();
        let fields = serde_json::to_vec(self).map_err(|e| SimError::SceneFormat {
            path: self.path(),
            message: format!("cannot serialize the scene: {e}"),
        })?;
        h.part(&fields);
        let mut names = vec![&self.robot.urdf, &self.desk.urdf];
        names.extend(self.blocks.iter().map(|b| &b.urdf));
        for n in names {
            h.part(self.read_asset(n)?.1.as_bytes());
        }
        Ok(h.hex())
    }
}
