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
/// The most `[[blocks]]` a scene may have: CALVIN's desks have three; each is a dynamic body
/// in every contact query and six numbers of `scene_obs`.
pub const MAX_BLOCKS: usize = 16;
/// The most solver iterations per physics step: rapier's default is 4 and CALVIN's scenes use
/// 4; past this the cost of a step grows without a gain in accuracy.
pub const MAX_SOLVER_ITERATIONS: usize = 100;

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
    /// Physics time step in seconds: 1/120 s, two of CALVIN's 1/240 s pybullet steps (the
    /// servo closes two updates' worth of a joint's error in it, `robot.control.servo_period`;
    /// halving the steps halved physics' cost, docs/speed.md).
    pub timestep: f32,
    /// Physics steps per control step (4 of 1/120 s make CALVIN's 30 Hz).
    pub substeps: u32,
    /// Gravity vector in m/s².
    pub gravity: [f32; 3],
    /// rapier's length unit (scales tolerances); about 0.1 for 5 cm objects.
    pub length_unit: f32,
    /// Contact stiffness (natural frequency, Hz) between dynamic bodies.
    pub contact_natural_frequency: f32,
    /// Contact stiffness (Hz) against fixed bodies.
    pub static_contact_natural_frequency: f32,
    /// Solver iterations per physics step: the substeps of rapier's TGS solver, each of which
    /// rebuilds every multibody's mass matrix (the largest cost of a step).
    pub solver_iterations: usize,
    /// PGS iterations inside each solver iteration (rapier's `num_internal_pgs_iterations`):
    /// the constraints solved again without a new mass matrix. rapier's default is 1; 8
    /// settle friction as CALVIN's does (a held block does not creep) and keep the button
    /// stream's closed fingers on CALVIN's at a fraction of the solver iterations' cost
    /// (docs/speed.md).
    pub pgs_iterations: usize,
    /// Distance (m) under which two shapes count as touching in contact snapshots.
    pub contact_distance: f32,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            timestep: 1.0 / 120.0,
            substeps: 4,
            gravity: [0.0, 0.0, -9.8],
            length_unit: 0.1,
            contact_natural_frequency: 240.0,
            static_contact_natural_frequency: 480.0,
            solver_iterations: 2,
            pgs_iterations: 8,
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
    /// of its iterations (pybullet's `stayCloseToZeroGain`, 0.001: CALVIN passes the neutral
    /// joints as rest poses); 0 turns it off.
    pub ik_rest_gain: f32,
    /// The IK's damping λ (pybullet's BussIK default, 0.6): each iteration closes only part
    /// of the error, so the solution stops short of a moving target, as CALVIN's does.
    pub ik_damping: f32,
    /// Iterations per IK solve at most (pybullet's default, 20).
    pub ik_max_iterations: u32,
    /// The IK stops once the TCP is this close to the target before a step (m; pybullet's
    /// default residual threshold, 1e-4).
    pub ik_residual: f32,
    /// Metres per unit of a relative position action.
    pub max_rel_pos: f32,
    /// Radians per unit of a relative orientation action.
    pub max_rel_orn: f32,
    /// Share of a joint's remaining error the servo asks to close on each physics step
    /// (pybullet's `POSITION_CONTROL` with its default `positionGain` 0.1, which CALVIN uses:
    /// a commanded velocity of `gain · error / dt`).
    pub servo_gain: f32,
    /// How often pybullet's servo acts (s; CALVIN's physics step, 1/240). A physics step
    /// that spans several periods closes the compounded share of the error, as that many
    /// servo updates would (`1 - (1 - gain)^n`: 0.19 for a step of 1/120 s); a shorter step
    /// closes `servo_gain` per step.
    pub servo_period: f32,
    /// Arm joint speed cap (rad/s; CALVIN's `max_velocity` 2).
    pub arm_max_velocity: f32,
    /// Finger speed cap (m/s per finger; CALVIN's `maxVelocity=1`).
    pub finger_max_velocity: f32,
    /// How hard the arm's velocity motors hold the servo's speed (acceleration-based damping,
    /// 1/s; large is a stiff velocity constraint, as pybullet's motor is).
    pub arm_damping: f32,
    /// Arm motor force limit (N·m).
    pub arm_max_force: f32,
    /// Finger opening width commanded by "open" (m, both fingers together).
    pub gripper_open_width: f32,
    /// Finger motor force when opening (N).
    pub gripper_open_force: f32,
    /// Finger motor force when closing (N, per finger). CALVIN's is 200; the default is 50
    /// (a deviation, docs/fidelity.md): the solver's error on a block pinched between two
    /// fingers grows with force x substep length squared, and at 200 N with substeps of
    /// 1/240 s a held block shook loose within 2 s (at 1/480 s, the world until 2026-12-22,
    /// 200 N held). 50 N holds the 1 kg blocks without slip (`sim/tests/manipulation.rs`).
    pub gripper_close_force: f32,
    /// How far past its setpoint the closing fingers' spring carries them in one physics step,
    /// as a factor of the setpoint's lead; the lead is divided by it, so the fingers move what
    /// CALVIN's servo moves them. It depends on the solver: 1.0 fits the fixture `gripper` with
    /// physics steps of 1/120 s at 2 solver x 8 PGS iterations (the default: widths within 0.4
    /// mm of CALVIN's); 0.95 fitted at 1/240 s, 2 x 4; 1.107 at 1/240 s, 4 x 1 (free fingers
    /// closed by 0.889 of the error per physics step where CALVIN's servo closes 0.9).
    pub spring_overshoot: f32,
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
            ik_rest_gain: 0.001,
            ik_damping: 0.6,
            ik_max_iterations: 20,
            ik_residual: 1.0e-4,
            max_rel_pos: 0.02,
            max_rel_orn: 0.05,
            servo_gain: 0.1,
            servo_period: 1.0 / 240.0,
            arm_max_velocity: 2.0,
            finger_max_velocity: 1.0,
            arm_damping: 1.0e5,
            arm_max_force: 200.0,
            gripper_open_width: 0.08,
            gripper_open_force: 2.0,
            gripper_close_force: 50.0,
            spring_overshoot: 1.0,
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

/// The default [`DeskParts::button_limit_stiffness`], fitted to CALVIN's button fixture. A
/// stiffer stop follows CALVIN's travel closer but the press then pries the closed fingers
/// apart further than CALVIN's (worst travel / finger width error: 0.9e5 5.1 / 1.2 mm, 1e5
/// 4.5 / 2.2 mm, 1.2e5 3.5 / 3.5 mm).
pub const BUTTON_LIMIT_STIFFNESS: f32 = 1.0e5;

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
    /// Spring stiffness of the button (N/m) before the force limit; the spring is preloaded by
    /// the button's weight, so it rests at 0.
    pub button_stiffness: f32,
    /// Stiffness (N/m) of the button's end stop: pressed past its joint limit the button
    /// gives way as pybullet's joint-limit constraint does under the arm's push (CALVIN's
    /// button reaches 0.0298 against its limit 0.020). 0 makes the stop rigid.
    pub button_limit_stiffness: f32,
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
            button_limit_stiffness: BUTTON_LIMIT_STIFFNESS,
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
pub(crate) fn default_block_mass() -> f32 {
    1.0
}
pub(crate) fn default_block_friction() -> f32 {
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
        let text = crate::input::read_text(path, crate::input::limits::SCENE, "scene file")?;
        Scene::parse(&text, SceneSource::File(path.to_path_buf()), "")
    }

    /// Parses and validates scene text: syntax, values, assets, URDFs and the names the
    /// scene uses; fails listing every problem found. The layout's geometry needs a world:
    /// `World::new` checks it (and `playtable validate` does all of it).
    pub fn parse(text: &str, source: SceneSource, bundled_name: &str) -> Result<Scene> {
        match crate::validate::check_text(
            text,
            source,
            bundled_name,
            crate::validate::Depth::Assets,
        ) {
            (Some(scene), problems) if problems.is_empty() => Ok(scene),
            (_, problems) => Err(SimError::SceneInvalid(problems)),
        }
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

    /// Reads an asset the scene names: next to a file scene first, then the bundled assets.
    pub fn read_asset(&self, name: &str) -> Result<(PathBuf, String)> {
        if let SceneSource::File(scene_path) = &self.source {
            let dir = scene_path.parent().unwrap_or(Path::new("."));
            for candidate in [dir.join(name), dir.join("../assets").join(name)] {
                if candidate.is_file() {
                    let text = crate::input::read_text(
                        &candidate,
                        crate::input::limits::URDF,
                        "URDF file",
                    )?;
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
