//! Symbolic states, task preconditions and effects, and seeded chain generation (spec 6.1),
//! plus the reset vectors of a symbolic state (spec 6.5).

use std::fmt;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::hash::pyhash_fnv1_32;
use crate::numpy_rng::LegacyRandomState;
use crate::tasks::{Check, LightName, Part, Task, TaskTable};
use crate::world::World;

/// Where a block is, symbolically.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Place {
    /// On the desk top.
    Table,
    /// In the right shelf compartment.
    SliderRight,
    /// In the left shelf compartment.
    SliderLeft,
    /// In the gripper.
    Grasped,
    /// On top of another block.
    StackedTop,
    /// Under another block.
    StackedBottom,
    /// In the drawer.
    Drawer,
}

impl std::fmt::Display for Place {
    /// The name the chain files use (`stacked_top`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Place::Table => "table",
            Place::SliderRight => "slider_right",
            Place::SliderLeft => "slider_left",
            Place::Grasped => "grasped",
            Place::StackedTop => "stacked_top",
            Place::StackedBottom => "stacked_bottom",
            Place::Drawer => "drawer",
        })
    }
}

/// Where the sliding door is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Slider {
    /// Door on the right (joint 0): the left compartment is open.
    Right,
    /// Door on the left (joint max): the right compartment is open.
    Left,
}

/// Drawer state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Drawer {
    /// Closed.
    Closed,
    /// Open.
    Open,
}

/// CALVIN's symbolic state, serialized with CALVIN's keys (the published chain format).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SymState {
    /// LED on.
    pub led: u8,
    /// Bulb on.
    pub lightbulb: u8,
    /// Door position.
    pub slider: Slider,
    /// Drawer state.
    pub drawer: Drawer,
    /// Red block.
    pub red_block: Place,
    /// Blue block.
    pub blue_block: Place,
    /// Pink block.
    pub pink_block: Place,
    /// A block is held.
    pub grasped: u8,
}

const COLORS: [&str; 3] = ["red", "blue", "pink"];

impl SymState {
    /// `str(state.values())` of CALVIN's state dict in its key order (led, lightbulb, slider,
    /// drawer, red_block, blue_block, pink_block, grasped), the text CALVIN seeds a start
    /// state's random draws with: `dict_values([1, 1, 'left', 'open', 'slider_left', 'table',
    /// 'slider_right', 0])`.
    pub fn python_values(&self) -> String {
        let slider = match self.slider {
            Slider::Left => "left",
            Slider::Right => "right",
        };
        let drawer = match self.drawer {
            Drawer::Open => "open",
            Drawer::Closed => "closed",
        };
        format!(
            "dict_values([{}, {}, '{slider}', '{drawer}', '{}', '{}', '{}', {}])",
            self.led,
            self.lightbulb,
            self.red_block,
            self.blue_block,
            self.pink_block,
            self.grasped
        )
    }

    fn blocks(&self) -> [Place; 3] {
        [self.red_block, self.blue_block, self.pink_block]
    }
    fn set_block(&mut self, i: usize, p: Place) {
        match i {
            0 => self.red_block = p,
            1 => self.blue_block = p,
            _ => self.pink_block = p,
        }
    }
    fn index(color: &str) -> Option<usize> {
        COLORS.iter().position(|c| *c == color)
    }

    /// The open compartment: the door on the right exposes the left one.
    fn open_compartment(&self) -> Place {
        match self.slider {
            Slider::Right => Place::SliderLeft,
            Slider::Left => Place::SliderRight,
        }
    }

    /// Where CALVIN's `place_in_slider` puts a block, symbolically: the compartment on the
    /// door's side (`"slider": "right"` gives `"slider_right"`), which is the one the door
    /// covers, not the open one a lift from the shelf needs (see `docs/fidelity.md`, "Chains").
    /// Kept as CALVIN has it so that the generated lists are CALVIN's.
    fn placed_compartment(&self) -> Place {
        match self.slider {
            Slider::Right => Place::SliderRight,
            Slider::Left => Place::SliderLeft,
        }
    }

    /// The states a task can lead to from here, one per applicable branch.
    pub fn branches(&self, task: &Task) -> Vec<SymState> {
        let mut out = Vec::new();
        let free = self.grasped == 0;
        let blocks = self.blocks();
        match &task.check {
            Check::Rotate { block, .. } | Check::Push { block, .. } => {
                if let Some(i) = SymState::index(block) {
                    if blocks[i] == Place::Table && free {
                        out.push(*self);
                    }
                }
            }
            Check::MovePart {
                part: Part::Door,
                delta,
            } => {
                let (from, to) = if *delta > 0.0 {
                    (Slider::Right, Slider::Left)
                } else {
                    (Slider::Left, Slider::Right)
                };
                // CALVIN's `move_slider_*` need a free gripper (`"grasped": 0`), as every
                // task but a place and a stack does.
                if self.slider == from && free {
                    out.push(SymState {
                        slider: to,
                        ..*self
                    });
                }
            }
            Check::MovePart {
                part: Part::Drawer,
                delta,
            } => {
                let (from, to) = if *delta > 0.0 {
                    (Drawer::Closed, Drawer::Open)
                } else {
                    (Drawer::Open, Drawer::Closed)
                };
                if self.drawer == from && free {
                    out.push(SymState {
                        drawer: to,
                        ..*self
                    });
                }
            }
            Check::Lift { block, surface, .. } => {
                if let Some(i) = SymState::index(block) {
                    let ok = free
                        && match surface.as_str() {
                            "base_link" => blocks[i] == Place::Table,
                            "plank_link" => blocks[i] == self.open_compartment(),
                            "drawer_link" => {
                                blocks[i] == Place::Drawer && self.drawer == Drawer::Open
                            }
                            _ => false,
                        };
                    if ok {
                        let mut s = *self;
                        s.set_block(i, Place::Grasped);
                        s.grasped = 1;
                        out.push(s);
                    }
                }
            }
            Check::Place { surface } => {
                for (i, place) in blocks.iter().enumerate() {
                    if *place != Place::Grasped {
                        continue;
                    }
                    let dest = match surface.as_str() {
                        "plank_link" => Some(self.placed_compartment()),
                        "drawer_link" if self.drawer == Drawer::Open => Some(Place::Drawer),
                        _ => None,
                    };
                    if let Some(d) = dest {
                        let mut s = *self;
                        s.set_block(i, d);
                        s.grasped = 0;
                        out.push(s);
                    }
                }
            }
            Check::Stack { .. } => {
                for x in 0..3 {
                    for y in 0..3 {
                        if x != y && blocks[x] == Place::Grasped && blocks[y] == Place::Table {
                            let mut s = *self;
                            s.set_block(x, Place::StackedTop);
                            s.set_block(y, Place::StackedBottom);
                            s.grasped = 0;
                            out.push(s);
                        }
                    }
                }
            }
            Check::Unstack { .. } => {
                for x in 0..3 {
                    for y in 0..3 {
                        if x != y
                            && free
                            && blocks[x] == Place::StackedTop
                            && blocks[y] == Place::StackedBottom
                        {
                            let mut s = *self;
                            s.set_block(x, Place::Table);
                            s.set_block(y, Place::Table);
                            out.push(s);
                        }
                    }
                }
            }
            Check::PushIntoDrawer => {
                for x in 0..3 {
                    let others_in_slider = (0..3)
                        .filter(|&o| o != x)
                        .all(|o| matches!(blocks[o], Place::SliderLeft | Place::SliderRight));
                    if blocks[x] == Place::Table
                        && others_in_slider
                        && self.drawer == Drawer::Open
                        && free
                    {
                        let mut s = *self;
                        s.set_block(x, Place::Drawer);
                        out.push(s);
                    }
                }
            }
            Check::Toggle { light, from, to } => {
                let current = match light {
                    LightName::Led => self.led,
                    LightName::Bulb => self.lightbulb,
                };
                if free && current == *from as u8 {
                    let mut s = *self;
                    match light {
                        LightName::Led => s.led = *to as u8,
                        LightName::Bulb => s.lightbulb = *to as u8,
                    }
                    out.push(s);
                }
            }
        }
        out
    }

    /// CALVIN's 192 initial states in product order: 1 or 2 blocks on the table, no
    /// compartment holding two blocks, nothing grasped.
    pub fn initial_states() -> Vec<SymState> {
        let places = [Place::Table, Place::SliderRight, Place::SliderLeft];
        let mut out = Vec::new();
        for led in [0, 1] {
            for lightbulb in [0, 1] {
                for slider in [Slider::Right, Slider::Left] {
                    for drawer in [Drawer::Closed, Drawer::Open] {
                        for red_block in places {
                            for blue_block in places {
                                for pink_block in places {
                                    let b = [red_block, blue_block, pink_block];
                                    let on_table = b.iter().filter(|p| **p == Place::Table).count();
                                    let left =
                                        b.iter().filter(|p| **p == Place::SliderLeft).count();
                                    let right =
                                        b.iter().filter(|p| **p == Place::SliderRight).count();
                                    if (1..=2).contains(&on_table) && left <= 1 && right <= 1 {
                                        out.push(SymState {
                                            led,
                                            lightbulb,
                                            slider,
                                            drawer,
                                            red_block,
                                            blue_block,
                                            pink_block,
                                            grasped: 0,
                                        });
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        out
    }
}

impl fmt::Display for SymState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}",
            serde_json::to_string(self).map_err(|_| fmt::Error)?
        )
    }
}

/// CALVIN's eval reset `robot_obs` (spec 6.5): the neutral TCP, width and joints, gripper open.
#[allow(clippy::excessive_precision)]
pub const EVAL_ROBOT_OBS: [f32; 15] = [
    0.02586889,
    -0.2313129,
    0.5712808,
    3.09045411,
    -0.02908596,
    1.50013585,
    0.07999963,
    -1.21779124,
    1.03987629,
    2.11978254,
    -2.34205014,
    -0.87015899,
    1.64119093,
    0.55344928,
    1.0,
];

/// The `scene_obs` of the first chain of CALVIN's published list (spec 6.5): door left, drawer
/// open, both lights on, red and pink on the shelf, blue on the desk top.
#[allow(clippy::excessive_precision)]
pub const FIRST_EVAL_SCENE_OBS: [f32; 24] = [
    0.28,
    0.22,
    0.0,
    0.088,
    1.0,
    1.0,
    -0.24085166,
    0.09240447,
    0.46099001,
    0.0,
    0.0,
    1.88594101,
    0.22999541,
    -0.11999514,
    0.45999001,
    0.0,
    0.0,
    1.48814344,
    0.07034163,
    0.09240447,
    0.46099001,
    0.0,
    0.0,
    1.46839869,
];

/// One evaluation chain: an initial state and five tasks.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Chain {
    /// Initial symbolic state.
    pub state: SymState,
    /// Task names in order.
    pub tasks: Vec<String>,
}

/// Whether `tasks` can be done in order from `state`: exactly one applicable branch each, and
/// all categories distinct.
pub fn valid_chain(table: &TaskTable, state: &SymState, tasks: &[&Task]) -> bool {
    // Pairwise, not sorted into a vector: the generator asks this of ~200 draws per chain.
    let distinct = tasks
        .iter()
        .enumerate()
        .all(|(i, a)| tasks[..i].iter().all(|b| b.category != a.category));
    if !distinct {
        return false;
    }
    let _ = table;
    let mut s = *state;
    for t in tasks {
        let b = s.branches(t);
        if b.len() != 1 {
            return false;
        }
        s = b[0];
    }
    true
}

/// The numpy seed CALVIN gives initial state `i` (its index in product order) for list `seed`:
/// CALVIN's own list seeds state `i` with `i`; list `seed` takes the next 192 seeds after list
/// `seed - 1`'s, so no two lists share a state's stream (wrapping at numpy's 2^32).
fn state_seed(seed: u64, i: usize) -> u32 {
    (seed.wrapping_mul(192).wrapping_add(i as u64) & u64::from(u32::MAX)) as u32
}

/// The chain list for `seed`, drawn as CALVIN's `get_sequences` draws its 1000 (spec 6.1):
/// the chains spread over the 192 initial states in product order (the first states get one
/// more), each state's drawn with numpy's legacy generator seeded per state, five distinct
/// tasks at a time as `np.random.choice(tasks, 5, replace=False)` picks them (the head of a
/// permutation of the table), kept when each task has exactly one applicable branch and the
/// categories differ; then all shuffled with numpy seeded with `seed`. Seed 0 is CALVIN's
/// own list, chain for chain, with the bundled table (CALVIN's task order). A list of fewer
/// than 1000 chains is the head of the 1000-chain list, so `--chains 50` is a prefix of the
/// default run (CALVIN draws a shorter list afresh; its evaluation always draws 1000).
pub fn generate(table: &TaskTable, n: usize, seed: u64) -> Vec<Chain> {
    let states = SymState::initial_states();
    let total = n.max(1000);
    let (base, extra) = (total / states.len(), total % states.len());
    let amount = table.tasks.len().min(5);
    // Each state draws from its own stream, so the states run in parallel (rejection sampling
    // makes ~200 draws per chain) and the list is the same for any number of threads.
    let per_state: Vec<Vec<Chain>> = states
        .par_iter()
        .enumerate()
        .map(|(i, state)| {
            let count = base + usize::from(i < extra);
            let mut rng = LegacyRandomState::seed(state_seed(seed, i));
            let mut out = Vec::with_capacity(count);
            // A table without tasks has no chains to give.
            if amount == 0 {
                return out;
            }
            let mut order: Vec<usize> = Vec::with_capacity(table.tasks.len());
            let mut picked: Vec<&Task> = Vec::with_capacity(amount);
            while out.len() < count {
                // numpy's `permutation(n)`: `arange(n)` shuffled in place.
                order.clear();
                order.extend(0..table.tasks.len());
                rng.shuffle(&mut order);
                picked.clear();
                picked.extend(order[..amount].iter().map(|&k| &table.tasks[k]));
                if valid_chain(table, state, &picked) {
                    out.push(Chain {
                        state: *state,
                        tasks: picked.iter().map(|t| t.name.clone()).collect(),
                    });
                }
            }
            out
        })
        .collect();
    let mut chains: Vec<Chain> = per_state.into_iter().flatten().collect();
    // `temp_seed(seed)` then `np.random.shuffle(results)` (CALVIN: seed 0).
    LegacyRandomState::seed((seed & u64::from(u32::MAX)) as u32).shuffle(&mut chains);
    chains.truncate(n);
    chains
}

/// The reset vectors of a symbolic state, by CALVIN's recipe (spec 6.5): CALVIN's eval robot
/// vector, parts at their ends, lights as stated, blocks at the scene's eval positions. Which
/// table slot takes which block and the blocks' yaws (in [π/2 − π/8, π/2 + π/8], drawn red,
/// blue, pink) come from numpy's legacy generator seeded with pyhash's `fnv1_32` of
/// [`SymState::python_values`], exactly as CALVIN draws them: the same state gives CALVIN's
/// start state, on its published list and on any other.
pub fn reset_vectors(world: &World, state: &SymState) -> Result<([f32; 15], Vec<f32>), String> {
    let scene = &world.scene;
    let e = scene
        .eval
        .as_ref()
        .ok_or_else(|| format!("scene `{}` has no [eval] section", scene.name))?;
    let [door, drawer, _, switch] = world.part_ranges();
    let mut robot = [0.0f32; 15];
    robot[0..3].copy_from_slice(&e.tcp_position);
    robot[3..6].copy_from_slice(&e.tcp_euler);
    robot[6] = e.gripper_width;
    robot[7..14].copy_from_slice(&e.joints);
    robot[14] = 1.0;
    let mut s = vec![0.0f32; 24];
    // Parts at the ends of their ranges, as CALVIN's 0.28 / 0.22 / 0.088 in scene D.
    s[0] = if state.slider == Slider::Left {
        door[1]
    } else {
        door[0]
    };
    s[1] = if state.drawer == Drawer::Open {
        drawer[1]
    } else {
        drawer[0]
    };
    s[3] = if state.lightbulb == 1 {
        switch[1]
    } else {
        switch[0]
    };
    s[4] = state.lightbulb as f32;
    s[5] = state.led as f32;
    let mut rng = LegacyRandomState::seed(pyhash_fnv1_32(&state.python_values()));
    let mut slots = [e.table[0], e.table[1]];
    rng.shuffle(&mut slots);
    // CALVIN's range, in Python's doubles.
    let (lo, hi) = (
        std::f64::consts::FRAC_PI_2 - std::f64::consts::FRAC_PI_8,
        std::f64::consts::FRAC_PI_2 + std::f64::consts::FRAC_PI_8,
    );
    let b = state.blocks();
    for (i, place) in b.iter().enumerate() {
        let pos = match place {
            Place::SliderLeft => e.slider_left,
            Place::SliderRight => e.slider_right,
            Place::Table => {
                // Red takes T0; blue T1 if red is on the table too, else T0; pink T1.
                let red_on = b[0] == Place::Table;
                match i {
                    0 => slots[0],
                    1 if red_on => slots[1],
                    1 => slots[0],
                    _ => slots[1],
                }
            }
            other => {
                return Err(format!(
                    "block {i} is `{other}` in the chain's start state: expected `table`, `slider_left` or `slider_right`"
                ))
            }
        };
        let yaw = rng.uniform(lo, hi) as f32;
        s[6 + 6 * i..9 + 6 * i].copy_from_slice(&pos);
        // The eval spots are for CALVIN's block sizes; a scaled block rests higher or lower.
        s[8 + 6 * i] += world.block_rest_lift(i);
        s[11 + 6 * i] = yaw;
    }
    Ok((robot, s))
}

/// Writes a chain list in CALVIN's published format, byte for byte as CALVIN writes it
/// (`json.dump(list, f, indent=4)`): `[[state, [task x5]], ...]`, read back by
/// [`parse_sequences`]. `generate(table, 1000, 0)` so written is CALVIN's `eval_sequences.json`
/// (md5 `dd9695b4…`).
pub fn to_calvin_json(chains: &[Chain]) -> String {
    let pairs: Vec<(&SymState, &[String])> = chains
        .iter()
        .map(|c| (&c.state, c.tasks.as_slice()))
        .collect();
    let mut out = Vec::new();
    let mut ser = serde_json::Serializer::with_formatter(
        &mut out,
        serde_json::ser::PrettyFormatter::with_indent(b"    "),
    );
    // Writing plain data to memory does not fail; the text is UTF-8 by construction.
    pairs
        .serialize(&mut ser)
        .expect("chains serialize to memory");
    String::from_utf8(out).expect("serde_json writes UTF-8")
}

/// Reads a chain list in CALVIN's published format: `[[state, [task x5]], ...]`.
pub fn parse_sequences(text: &str, table: &TaskTable) -> Result<Vec<Chain>, String> {
    let raw: Vec<(SymState, Vec<String>)> = serde_json::from_str(text)
        .map_err(|e| format!("expected CALVIN's [[{{state}}, [tasks]], ...] format: {e}"))?;
    let mut out = Vec::with_capacity(raw.len());
    for (i, (state, tasks)) in raw.into_iter().enumerate() {
        for t in &tasks {
            if table.get(t).is_none() {
                return Err(format!("chain {i}: unknown task `{t}`"));
            }
        }
        // Evaluation resets put blocks only on the desk top or a shelf compartment
        // (CALVIN's lists do the same); refuse others here rather than at the chain's turn.
        for (color, place) in COLORS.iter().zip(state.blocks()) {
            if !matches!(place, Place::Table | Place::SliderLeft | Place::SliderRight) {
                return Err(format!(
                    "chain {i}: {color}_block is `{place}`: a chain starts with every block at `table`, `slider_left` or `slider_right`"
                ));
            }
        }
        if state.led > 1 || state.lightbulb > 1 || state.grasped != 0 {
            return Err(format!(
                "chain {i}: expected `led` and `lightbulb` 0 or 1 and `grasped` 0 in the start state, got {}, {} and {}",
                state.led, state.lightbulb, state.grasped
            ));
        }
        out.push(Chain { state, tasks });
    }
    Ok(out)
}
