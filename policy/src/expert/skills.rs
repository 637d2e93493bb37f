//! The expert's skills, each a short sequence of waypoints added to a [`Planner`]: let go,
//! grasp, lift, rotate, push into the drawer, place, stack, move the drawer or the
//! door, press the button, flip the switch. Tasks (`tasks.rs`) compose them.

use playtable_sim::math::euler_from_quat;
use playtable_sim::BodyRef;
use rapier3d::math::{Rotation, Vector};

use super::plan::{KeepGap, Planner, Release, CLOSE, OPEN};
use super::{down, wrap_near};

/// How far from its end (m) the door may rest and still leave a compartment open enough for
/// a grasp: a finished push rests there exactly.
const UNCOVERED: f32 = 0.02;
/// How far past the door's end (m) the push that uncovers a compartment aims.
const UNCOVER_PAST: f32 = 0.03;
/// Below this width (m) the fingers hold nothing between them.
const EMPTY_FINGERS: f32 = 0.01;
/// Room (m) a turned hand keeps from the cabinet's back wall.
const BACK_WALL_GAP: f32 = 0.005;
/// How far (m) above its grasp a block pushed into the drawer is carried over the desk's
/// front edge: at 1 cm, chain 169's red caught near the edge, pried the fingers open and
/// left them at about 1 m/s, over the drawer and onto the floor.
const DRAWER_PUSH_RISE: f32 = 0.02;
/// How far (m) from the button's pad an open finger must come down for a grasp to count as
/// clear of it.
const FINGER_PAD_CLEAR: f32 = 0.015;
/// Room (m) a block slid out of the pad's reach keeps beyond what its grasp needs, and from
/// the door's plate or the desk's front edge.
const PAD_SLIDE_ROOM: f32 = 0.005;
/// Control steps a block slid out of the pad's reach is left to come to rest.
const PAD_SLIDE_SETTLE: u32 = 10;
/// How far (m) an unstacked block's face is set from the lower block's before it goes down
/// its side: under the 1 mm the checks count as touching, so the two touch until it is down.
const UNSTACK_GAP: f32 = 0.0004;
/// How far (m) an unstacked block is raised off the lower one before it slides off it.
const UNSTACK_HOVER: f32 = 0.0005;
/// The gap (m) an unstacked block keeps above the other while it slides off it, by feedback
/// (`KeepGap`): half the 1 mm under which the checks count the two as touching.
const UNSTACK_KEPT_GAP: f32 = 0.0005;
/// Control steps an unstacked block is held off the other before it slides: the gap's
/// feedback (`KeepGap`) takes about this long to lift a block pressed on the other.
const UNSTACK_SETTLE: u32 = 8;
/// How far (m) below the desk top an unstacked block is pressed as it lands beside the other.
const UNSTACK_PRESS: f32 = 0.002;
/// How far (m) an unstacked block is slid away from the other once it rests on the desk top.
const UNSTACK_SLIDE: f32 = 0.012;
/// Door boxes whose bottom is within this height (m) of the desk top can meet a block on the
/// top or on another block there (two blocks stand 8 cm high).
const LOW_DOOR_PART: f32 = 0.1;
impl Planner<'_> {
    /// A block the hand touches.
    pub fn held_block(&self) -> Option<usize> {
        let snap = self.world.snapshot();
        snap.robot_contacts.iter().find_map(|c| match c.body {
            BodyRef::Block(i) => Some(i),
            _ => None,
        })
    }

    /// A block the hand holds in the air (touching nothing but the robot).
    pub fn carried_block(&self) -> Option<usize> {
        let snap = self.world.snapshot();
        self.held_block().filter(|&i| {
            snap.blocks[i]
                .contacts
                .iter()
                .all(|c| c.body == BodyRef::Robot)
        })
    }

    /// The scene index of the block named `name`.
    pub fn block_index(&self, name: &str) -> Option<usize> {
        self.world.scene.blocks.iter().position(|b| b.name == name)
    }

    /// A desk link's frame origin (zero when the desk has no such link).
    pub fn frame(&self, name: &str) -> Vector {
        self.world
            .desk_link_pose(name)
            .map(|p| p.translation)
            .unwrap_or(Vector::ZERO)
    }

    /// Half of block `i`'s extent along x, as it lies.
    pub fn half_x(&self, i: usize) -> f32 {
        let h = self.world.block_half_extents(i);
        let yaw = euler_from_quat(self.world.block_pose(i).rotation)[2];
        h[0] * yaw.cos().abs() + h[1] * yaw.sin().abs()
    }

    /// Half of block `i`'s extent along y, as it lies.
    pub fn half_y(&self, i: usize) -> f32 {
        let h = self.world.block_half_extents(i);
        let yaw = euler_from_quat(self.world.block_pose(i).rotation)[2];
        h[0] * yaw.sin().abs() + h[1] * yaw.cos().abs()
    }

    /// Gripper yaw that closes across block `i`'s 4 cm side, nearest to `reference`.
    pub fn grasp_yaw(&self, i: usize, reference: f32) -> f32 {
        use std::f32::consts::{FRAC_PI_2, PI};
        let world = self.world;
        let open = self.desk.gripper_open;
        let h = world.block_half_extents(i);
        let yaw = euler_from_quat(world.block_pose(i).rotation)[2];
        // Fingers close along (sin ψ, -cos ψ): across the block's shorter horizontal side,
        // or across either side when both fit the open fingers.
        let across_y = if h[1] <= h[0] { yaw } else { yaw + FRAC_PI_2 };
        // Either side fits when the longer one leaves 7 mm either side in the open gripper.
        let both_fit = h[0].max(h[1]) < open / 2.0 - 0.007;
        let candidates: Vec<f32> = if both_fit {
            vec![across_y, across_y + FRAC_PI_2]
        } else {
            vec![across_y]
        };
        // Under the cabinet roof the hand must lie along x (ψ near π/2 mod π); elsewhere stay
        // near the current wrist yaw.
        let under_roof = world.block_pose(i).translation.y > self.desk.roof_y;
        // Along x is +π/2 or -π/2, the same grasp: take the one the wrist's last joint turns
        // toward with the most room left. The hand turns the short way, and each radian of
        // yaw turns that joint back by about one: from a yaw past -π/2 with the joint near its
        // limit, the short way to +π/2 ran it into the limit, where the hand stayed stuck
        // short of the block (4 of 7 failed `lift_*_slider` in the 1000 chains).
        let q7 = world.robot_obs()[13];
        let along_x = [FRAC_PI_2, -FRAC_PI_2]
            .into_iter()
            .min_by(|a, b| {
                let after =
                    |yaw: f32| (q7 - (wrap_near(yaw, reference, 2.0 * PI) - reference)).abs();
                after(*a).total_cmp(&after(*b))
            })
            .unwrap_or(FRAC_PI_2);
        // Exactly along x when the block's x extent fits the open fingers: closing turns it
        // square. A hand turned 22° to match a block reaches over the back wall, where the
        // LED stands (13 of 38 failed lifts from the cabinet in 1000 chains).
        let x_extent = 2.0 * (h[0] * yaw.cos().abs() + h[1] * yaw.sin().abs());
        if under_roof && x_extent < open - 0.012 {
            // Unless the hand along x cannot straddle the block clear of a housing (its end
            // met the incline and the fingers closed over the block's top: 17 of the 18
            // failed `lift_pink_block_slider` in the 1000 chains, the big block turned ~18°
            // beside the right housing). Turned across the block's side as it lies, the open
            // fingers leave room to shift the hand clear, if its corners clear the back wall;
            // or, where neither grasp clears it, nearer clear than along x (chain 674 of
            // CALVIN's list: 1.6 mm short turned, 9 mm along x, whose end met the housing).
            let turned = candidates
                .iter()
                .map(|a| wrap_near(*a, FRAC_PI_2, PI))
                .min_by(|a, b| (a - FRAC_PI_2).abs().total_cmp(&(b - FRAC_PI_2).abs()))
                .unwrap_or(FRAC_PI_2);
            if !self.housing_fits(i, FRAC_PI_2)
                && self.housing_short(i, turned) < self.housing_short(i, FRAC_PI_2)
                && self.clears_back_wall(i, turned)
            {
                return wrap_near(turned, along_x, PI);
            }
            return along_x;
        }
        // In the drawer the fingers open along x too, where its side walls leave room
        // (`DeskGeometry::drawer_free_x`): along y they open toward the front wall and the
        // desk top's front face, 14 cm apart in a drawer open 0.165 m, and a finger landing on
        // the wall's top pushed the drawer shut (3 of 21 lifts from the drawer on CALVIN's
        // list, entries 149, 169, 513).
        let in_drawer = world.block_pose(i).translation.z < self.desk.desk_top_z;
        let goal = if under_roof || in_drawer {
            FRAC_PI_2
        } else {
            reference
        };
        let off = |a: f32| (wrap_near(a, goal, PI) - goal).abs();
        // On the desk top, open fingers coming down on the button's pad press the button (a
        // block pushed against the pad, gripped across toward it: 5 of the 28 failed chains on
        // CALVIN's list were an LED toggle after the LED had been switched so): of two grasps,
        // the one whose fingers land clear of the pad.
        let pad_clear = |a: f32| {
            let c = world.block_pose(i).translation;
            let across = Vector::new(a.sin(), -a.cos(), 0.0) * (open / 2.0);
            [c + across, c - across]
                .iter()
                .map(|f| self.top_obstacle_distance(*f))
                .fold(f32::MAX, f32::min)
                >= FINGER_PAD_CLEAR
        };
        let candidates = if !under_roof && !in_drawer && candidates.len() == 2 {
            let clear: Vec<f32> = candidates
                .iter()
                .copied()
                .filter(|a| pad_clear(*a))
                .collect();
            if clear.len() == 1 {
                clear
            } else {
                candidates
            }
        } else {
            candidates
        };
        let best = candidates
            .into_iter()
            .min_by(|a, b| off(*a).total_cmp(&off(*b)))
            .unwrap_or(across_y);
        wrap_near(best, if under_roof { along_x } else { reference }, PI)
    }

    /// Slide block `i`, on the desk top, along y out of the button's pad's reach when a
    /// grasp at `yaw` would bring an open finger down on the pad (a big block, which has one
    /// grasp only, pushed against it: the finger pressed the button, and a later LED toggle
    /// found the LED already switched: chains 554 and 720 of CALVIN's list). Toward the door
    /// when there is room, else toward the front. Whether it planned the slide: the grasp
    /// then waits for the next plan, made from where the block has come to rest.
    pub fn slide_clear_of_pad(&mut self, i: usize, yaw: f32) -> bool {
        let c = self.world.block_pose(i).translation;
        if !self.desk.on_desk_top(c.to_array()) {
            return false;
        }
        let reach = self.desk.gripper_open / 2.0;
        let across = Vector::new(yaw.sin(), -yaw.cos(), 0.0) * reach;
        let fingers = [c + across, c - across];
        let Some(b) = self.desk.top_obstacles.iter().find(|b| {
            fingers.iter().any(|f| {
                let dx = (b.min[0] - f.x).max(f.x - b.max[0]).max(0.0);
                let dy = (b.min[1] - f.y).max(f.y - b.max[1]).max(0.0);
                dx.hypot(dy) < FINGER_PAD_CLEAR
            })
        }) else {
            return false;
        };
        let hy = self.half_y(i);
        // The fingers' y, either side of the block's centre, and the room they must keep.
        let spread = across.y.abs() + PAD_SLIDE_ROOM;
        let back = b.max[1] + FINGER_PAD_CLEAR + spread;
        let front = b.min[1] - FINGER_PAD_CLEAR - spread;
        // Toward the door only where it stays clear of the door, whose handle reaches 3 cm in
        // front of its plate down to a block's height: lifted against the handle, a block
        // slid there was dragged out of the grip (chain 656).
        let hx = self.half_x(i);
        let door_clear = [-hx, 0.0, hx]
            .iter()
            .all(|dx| self.door_distance(Vector::new(c.x + dx, back + hy, c.z)) >= PAD_SLIDE_ROOM);
        let to = if door_clear && back + hy + PAD_SLIDE_ROOM <= self.desk.door_plate_y {
            back
        } else if front - hy - PAD_SLIDE_ROOM >= self.desk.front_y {
            front
        } else {
            return false;
        };
        let dy = to - c.y;
        self.slide(i, Vector::Y * dy.signum(), dy.abs(), None);
        // Wait for it to come to rest before the grasp is planned.
        self.set_gripper(CLOSE, PAD_SLIDE_SETTLE);
        true
    }

    /// The least distance in the desk plane from `p` to the desk top's obstacles (the
    /// button's pad), `f32::MAX` without any.
    fn top_obstacle_distance(&self, p: Vector) -> f32 {
        self.desk
            .top_obstacles
            .iter()
            .map(|b| {
                let dx = (b.min[0] - p.x).max(p.x - b.max[0]).max(0.0);
                let dy = (b.min[1] - p.y).max(p.y - b.max[1]).max(0.0);
                dx.hypot(dy)
            })
            .fold(f32::MAX, f32::min)
    }

    /// The least distance in the desk plane from `p` to the door's boxes that come down to
    /// within `LOW_DOOR_PART` of the desk top, where the door is now: its handle reaches 3 cm
    /// in front of its plate and down to a block's height above the top, so a block slid
    /// toward the door along the desk, or along a block it rests on, meets it (chain 96 of
    /// CALVIN's list: an unstacked block slid into the handle, stuck on the lower block's
    /// edge and left it in the air). `f32::MAX` without a door.
    fn door_distance(&self, p: Vector) -> f32 {
        let Some(link) = self.world.desk_frame_link("door_handle") else {
            return f32::MAX;
        };
        self.world
            .desk_link_boxes(link)
            .iter()
            .filter(|b| b.min[2] < self.desk.top_z + LOW_DOOR_PART)
            .map(|b| {
                let dx = (b.min[0] - p.x).max(p.x - b.max[0]).max(0.0);
                let dy = (b.min[1] - p.y).max(p.y - b.max[1]).max(0.0);
                dx.hypot(dy)
            })
            .fold(f32::MAX, f32::min)
    }

    /// How far (x) to move a hand lying along x (or nearly) over block `i` in the cabinet
    /// toward the cabinet's middle, so that its ends clear the slanted housings beside the
    /// shelf (the cabinet's side faces), at most as far as the open fingers still straddle the
    /// block (closing then slides it under the hand). Upright over a block within its
    /// half-length of a housing, the hand hit the incline (CALVIN's geometry: 0 of 17 such
    /// lifts worked).
    fn housing_shift(&self, i: usize, yaw: f32) -> f32 {
        let (wanted, room) = self.housing_need(i, yaw);
        wanted.clamp(-room, room)
    }

    /// Whether a hand at `yaw` over block `i` can be shifted clear of the housings with its
    /// open fingers still around the block.
    fn housing_fits(&self, i: usize, yaw: f32) -> bool {
        let (wanted, room) = self.housing_need(i, yaw);
        wanted.abs() <= room
    }

    /// How much further (m) than the open fingers allow a hand at `yaw` over block `i` would
    /// have to move to clear the housings (0 when it fits).
    fn housing_short(&self, i: usize, yaw: f32) -> f32 {
        let (wanted, room) = self.housing_need(i, yaw);
        (wanted.abs() - room).max(0.0)
    }

    /// The shift (x) that would clear the housings for a hand at `yaw` over block `i`, and the
    /// most the open fingers allow; nothing for a hand far from lying along x.
    fn housing_need(&self, i: usize, yaw: f32) -> (f32, f32) {
        let (s, c) = (yaw.sin().abs(), yaw.cos().abs());
        if s <= 0.9 {
            return (0.0, 0.0);
        }
        let x = self.world.block_pose(i).translation.x;
        // The hand's half extent along x, its corners turned by yaw - π/2.
        let half = self.desk.hand_half_length * s + self.desk.hand_half_width * c + 0.002;
        // A shift along x moves the open fingers along their closing axis by its sine.
        let slack = self.desk.gripper_open / 2.0 - self.half_across(i, yaw) - 0.004;
        let room = slack.max(0.0) / s;
        let [left, right] = self.desk.cabinet_x;
        let wanted = if x + half > right {
            -(x + half - right)
        } else if x - half < left {
            left - (x - half)
        } else {
            0.0
        };
        (wanted, room)
    }

    /// Whether a hand at `yaw` gripping block `i` keeps its corners off the cabinet's back
    /// wall (a hand turned 22° to match a block deep in the cabinet reached over it, where the
    /// LED stands).
    fn clears_back_wall(&self, i: usize, yaw: f32) -> bool {
        let y = self
            .world
            .block_pose(i)
            .translation
            .y
            .min(self.desk.deep_grip_y);
        let half_y = self.desk.hand_half_length * yaw.cos().abs()
            + self.desk.hand_half_width * yaw.sin().abs();
        y + half_y + BACK_WALL_GAP <= self.desk.cabinet_back_y
    }

    /// Half of block `i`'s extent along the closing axis of fingers at `yaw`.
    fn half_across(&self, i: usize, yaw: f32) -> f32 {
        let h = self.world.block_half_extents(i);
        let d = yaw - euler_from_quat(self.world.block_pose(i).rotation)[2];
        h[0] * d.sin().abs() + h[1] * d.cos().abs()
    }

    /// Push the door to the end that uncovers the compartment block `i` lies in, when it
    /// rests part-way: a `move_slider_*` subtask ends at its threshold and the door coasts to
    /// rest with its plate over part of the other compartment (0.07 of 0.28 m after a push to
    /// the right in D), where the hand, lying along x, meets the plate's lower edge on its way
    /// down (all 3 failed lifts from the cabinet in D's first 300 chains).
    pub fn uncover(&mut self, i: usize) {
        let p = self.world.block_pose(i).translation;
        let surfaces = &self.world.scene.surfaces;
        let (Some(l), Some(r)) = (surfaces.get("slider_left"), surfaces.get("slider_right")) else {
            return;
        };
        if p.y <= self.desk.roof_y {
            return;
        }
        let mid = 0.25 * (l.min[0] + l.max[0] + r.min[0] + r.max[0]);
        let q = self.world.scene_obs()[0];
        let [lo, hi] = self.world.part_ranges()[0];
        // The door at its low end leaves the left compartment open (see `cabinet_spot`).
        let delta = if p.x < mid { lo - q } else { hi - q };
        if delta.abs() > UNCOVERED {
            self.push_door(delta, UNCOVER_PAST);
        }
    }

    /// Let go and back off when the hand still touches something a task does not need: a
    /// subtask can end with the hand closed on a block (a rotate or a push counts once the
    /// block rests), on the switch, on a handle.
    pub fn let_go(&mut self, keeps_block: bool) {
        let carried = self.carried_block().is_some();
        let touching = !self.world.snapshot().robot_contacts.is_empty();
        if touching && !(keeps_block && carried) {
            // Fingers closed on nothing against a block's side (a push counts mid-slide):
            // opening there would kick the block on, as the fingers open along the push.
            let empty = self.world.robot_obs()[6] < EMPTY_FINGERS;
            if empty && self.held_block().is_some() {
                let (p, r) = self.end_pose();
                self.go(p + Vector::new(0.0, 0.0, 0.06), r, CLOSE, 0);
                return;
            }
            self.set_gripper(OPEN, 5);
            let (p, r) = self.end_pose();
            self.go(p + Vector::new(0.0, 0.0, 0.06), r, OPEN, 0);
        }
    }

    /// Grasp block `i` where it lies, with the given yaw; the grip point.
    pub fn grasp(&mut self, i: usize, yaw: f32) -> Vector {
        let mut c = self.world.block_pose(i).translation;
        let in_cabinet = c.y > self.desk.roof_y;
        if in_cabinet {
            // Deep in the cabinet, grip the block's front part: the hand stays clear of the
            // back wall and what stands on it.
            c.y = c.y.min(self.desk.deep_grip_y);
            c.x += self.housing_shift(i, yaw);
        }
        let r = down(yaw, 0.0);
        let t = self.tuning;
        self.approach(Vector::new(c.x, c.y, c.z + t.approach_height), r, OPEN);
        if in_cabinet {
            self.reach_last();
        }
        let at = Vector::new(c.x, c.y, c.z + t.grip_above_centre);
        self.go_slow(at, r, OPEN, 4);
        if in_cabinet {
            self.reach_last();
        }
        self.set_gripper(CLOSE, 6);
        at
    }

    /// Grasp block `i` and lift it, holding it up.
    pub fn lift(&mut self, i: usize, yaw: f32) {
        let at = self.grasp(i, yaw);
        let up = Vector::new(0.0, 0.0, self.tuning.lift_height);
        self.go(at + up, down(yaw, 0.0), CLOSE, 30);
    }

    /// Take block `i` off block `j` so that it rests on the desk top when it leaves `j`: the
    /// unstack check passes the moment the two stop touching, and the next subtask (a push or
    /// lift of either block) needs it resting then. Lifted off, it was in the hand in the air
    /// (11 of the 32 failed chains on CALVIN's list: "not resting on anything at the start").
    /// Gripped across the side that stays clear of `j` and turned onto `j`'s long axis, it is
    /// held `UNSTACK_KEPT_GAP` off `j` by feedback on the measured gap (`KeepGap`: closing the
    /// fingers presses it on `j` and holds the hand millimetres above its command, so a
    /// planned hover left it dragging `j`), slid off `j`'s top until its face is `UNSTACK_GAP`
    /// from `j`'s end, lowered down `j`'s side onto the desk and slid away. Falls back to
    /// lifting it when neither end of `j` (either axis of a square `j`) has room on the desk
    /// top, the door's handle counted.
    pub fn unstack(&mut self, i: usize, j: usize, yaw0: f32) {
        use std::f32::consts::FRAC_PI_2;
        let world = self.world;
        let yaw = self.grasp_yaw(i, yaw0);
        let (pi, pj) = (world.block_pose(i), world.block_pose(j));
        let (ei, ej) = (world.block_half_extents(i), world.block_half_extents(j));
        let yaw_i = euler_from_quat(pi.rotation)[2];
        let yaw_j = euler_from_quat(pj.rotation)[2];
        // The hand's along axis (cos ψ, sin ψ) is the slide's: the fingers, closing across it,
        // stay on the faces that do not meet `j`. Turned the short way onto `j`'s long axis,
        // so that `i` ends at `j`'s end, clear of the faces a grasp of `j` closes on.
        let long_j = if ej[0] >= ej[1] {
            yaw_j
        } else {
            yaw_j + FRAC_PI_2
        };
        let along_i = if (yaw - yaw_i).cos().abs() > 0.7 {
            ei[0]
        } else {
            ei[1]
        };
        let cj = pj.translation;
        let ci = pi.translation;
        let land_z = self.desk.top_z + ei[2];
        // The room at the end of `j` along `axis` on side `s` (+1, -1), where `i` lands and
        // where it glides to; `None` where either lies off the desk top or in something.
        let room = |axis: f32, along_j: f32, s: f32| -> Option<f32> {
            let u = Vector::new(axis.cos(), axis.sin(), 0.0);
            let reach = along_i + along_j + UNSTACK_GAP;
            let away = cj + u * (s * (reach + UNSTACK_SLIDE));
            let land = cj + u * (s * reach);
            [land, away]
                .iter()
                .map(|p| self.landing_room(i, j, Vector::new(p.x, p.y, land_z), along_i))
                .try_fold(f32::MAX, |m, r| r.map(|r| m.min(r)))
        };
        let best_side = |axis: f32, along_j: f32| {
            [1.0f32, -1.0]
                .into_iter()
                .filter_map(|s| room(axis, along_j, s).map(|r| (axis, along_j, s, r)))
                .max_by(|a, b| a.3.total_cmp(&b.3))
        };
        // A square `j` has no long axis: its other axis serves as well when neither end of
        // the first has room (chain 96: one end at the desk's front edge, the other at the
        // door's handle). Off a long `j`'s side instead, `i` landed tilted against it when it
        // turned in the grip on the way down (chains 67, 265): it is lifted off then.
        let square = (ej[0] - ej[1]).abs() < 1e-3;
        let chosen = best_side(long_j, ej[0].max(ej[1])).or_else(|| {
            square
                .then(|| best_side(long_j + FRAC_PI_2, ej[0]))
                .flatten()
        });
        let Some((axis, along_j, s, _)) = chosen else {
            self.lift(i, yaw);
            return;
        };
        // A square `i` is gripped across whichever pair of faces leaves the hand nearest the
        // slide's axis, so that it turns on `j` by at most an eighth of a turn: turned up to
        // a quarter, the rotation that came next failed in chains 268 and 559 of CALVIN's
        // list (the only chains of the 1000 it changes).
        let yaw = if (ei[0] - ei[1]).abs() < 1e-3 {
            self.grasp_yaw(i, axis)
        } else {
            yaw
        };
        let turned = wrap_near(axis, yaw, std::f32::consts::PI);
        // The way `i` slides off (along `turned`, one way or the other).
        let dir = Vector::new(axis.cos(), axis.sin(), 0.0) * s;
        let reach = along_i + along_j + UNSTACK_GAP;
        let at = self.grasp(i, yaw);
        let r = down(turned, 0.0);
        // Turned in place, still resting on `j`, then raised by less than the checks' 1 mm so
        // that it slides off without dragging `j` along (resting on it, it tipped `j` over).
        let hover = at + Vector::new(0.0, 0.0, UNSTACK_HOVER);
        self.go_slow(at, r, CLOSE, 2);
        let keep = KeepGap {
            block: i,
            below: j,
            gap: UNSTACK_KEPT_GAP,
        };
        self.go_slow(hover, r, CLOSE, UNSTACK_SETTLE);
        self.keep_gap_last(keep);
        // Slid along `dir` until its face is the gap from `j`'s (the hand grips the centre).
        let offset = (ci - cj).dot(dir);
        let beside = hover + dir * (reach - offset);
        self.go_slow(beside, r, CLOSE, 4);
        self.keep_gap_last(keep);
        // Down `j`'s side onto the desk top, then away from `j` just off the desk (pressed on
        // it, it stuck and the fingers slid over it: the two kept touching and it replanned).
        let down_by = ci.z + UNSTACK_HOVER - land_z + UNSTACK_PRESS;
        let low = beside - Vector::new(0.0, 0.0, down_by);
        self.go_slow(low, r, CLOSE, 3);
        let glide = low + Vector::new(0.0, 0.0, UNSTACK_PRESS + UNSTACK_HOVER);
        self.go_slow(glide, r, CLOSE, 1);
        self.go_slow(glide + dir * UNSTACK_SLIDE, r, CLOSE, 2);
    }

    /// Where block `i` must move (in the desk plane) to turn clear of the blocks beside it:
    /// away from the nearest one by what its corners would sweep into it (an unstacked block
    /// rests a millimetre from the other), at most 6 cm; nothing when it is clear or the
    /// spot would leave the desk top.
    fn turning_room(&self, i: usize) -> Vector {
        let w = self.world;
        let c = w.block_pose(i).translation;
        let e = w.block_half_extents(i);
        let r_i = e[0].hypot(e[1]);
        let nearest = (0..w.num_blocks())
            .filter(|&k| k != i)
            .map(|k| {
                let p = w.block_pose(k).translation;
                let ek = w.block_half_extents(k);
                let d = Vector::new(c.x - p.x, c.y - p.y, 0.0);
                (d, ek[0].hypot(ek[1]), (p.z - c.z).abs() < 0.03)
            })
            .filter(|(_, _, level)| *level)
            .min_by(|a, b| (a.0.length() - a.1).total_cmp(&(b.0.length() - b.1)));
        let Some((d, r_k, _)) = nearest else {
            return Vector::ZERO;
        };
        let need = r_i + r_k + 0.005 - d.length();
        if need <= 0.0 {
            return Vector::ZERO;
        }
        let shift = d.normalize_or_zero() * need.min(0.06);
        let to = c + shift;
        if self.landing_room(i, i, to, r_i).is_some() {
            shift
        } else {
            Vector::ZERO
        }
    }

    /// The room around a block `i` of half length `half` set down at `p` (its centre) on the
    /// desk top: the least distance to the desk top's edges, its obstacles and the other
    /// blocks but `j`; `None` where it would not lie on the desk top.
    fn landing_room(&self, i: usize, j: usize, p: Vector, half: f32) -> Option<f32> {
        let d = self.desk;
        if !d.on_desk_top(p.to_array())
            || p.y - half < d.front_y
            || p.y + half > d.roof_y.min(d.door_plate_y)
        {
            return None;
        }
        let mut room = (p.y - half - d.front_y).min(d.roof_y.min(d.door_plate_y) - p.y - half);
        room = room.min(self.top_obstacle_distance(p) - half);
        room = room.min(self.door_distance(p) - half);
        for k in (0..self.world.num_blocks()).filter(|&k| k != i && k != j) {
            let c = self.world.block_pose(k).translation;
            let e = self.world.block_half_extents(k);
            let far = ((c.x - p.x).powi(2) + (c.y - p.y).powi(2)).sqrt();
            room = room.min(far - half - e[0].max(e[1]));
        }
        (room > 0.0).then_some(room)
    }

    /// Grasp block `i`, move it clear of a block right beside it (`turning_room`),
    /// turn it by `turn` rad about z just above the desk, let it drop the last millimetres and
    /// back off.
    pub fn rotate(&mut self, i: usize, yaw: f32, turn: f32) {
        let at = self.grasp(i, yaw);
        let at = at + self.turning_room(i);
        let up = at + Vector::new(0.0, 0.0, 0.025);
        self.go(up, down(yaw, 0.0), CLOSE, 1);
        self.go(up, down(yaw + turn, 0.0), CLOSE, 2);
        // Let it drop the last millimetres: the check passes when it lands, with the fingers
        // already off it, so the next subtask starts with a free block.
        let t = self.tuning;
        self.go(
            at + Vector::new(0.0, 0.0, t.drop),
            down(yaw + turn, 0.0),
            CLOSE,
            2,
        );
        self.set_gripper(OPEN, 4);
        self.go(
            at + Vector::new(0.0, 0.0, t.retreat_height),
            down(yaw + turn, 0.0),
            OPEN,
            30,
        );
    }

    /// Grasp block `i` on the desk top, slide it over the front edge above the open drawer
    /// and let go.
    pub fn push_into_drawer(&mut self, i: usize, yaw: f32) {
        let at = self.grasp(i, yaw);
        // Over the middle part of the drawer: a block dropped next to its side wall leaves no
        // room for a finger when it is lifted out again (4 of 4 failed lifts of the red block
        // from the drawer in 1000 chains).
        let d = self.frame("drawer_inside").x;
        let free = self.desk.drawer_free_x;
        let x = at.x.clamp(d - free, d + free);
        let over = Vector::new(x, self.desk.drawer_drop_y, at.z + DRAWER_PUSH_RISE);
        self.go(over, down(yaw, 0.0), CLOSE, 2);
        self.set_gripper(OPEN, 6);
        let up = Vector::new(0.0, 0.0, self.tuning.lift_height);
        self.go(over + up, down(yaw, 0.0), OPEN, 30);
    }

    /// Put the held block down at `dest` (its centre), let go and back off.
    pub fn place_at(&mut self, dest: Vector) {
        let yaw = Planner::tcp_yaw(self.world);
        let held = self.held_block();
        let tcp = self.world.robot_obs();
        let tcp_p = Vector::new(tcp[0], tcp[1], tcp[2]);
        let below = held
            .map(|i| tcp_p.z - self.world.block_pose(i).translation.z)
            .unwrap_or(0.0);
        let target = Vector::new(dest.x, dest.y, dest.z + below);
        self.put_down(target, yaw, 2, 6);
    }

    /// Lower the held block from above to the TCP target `p`, hold `settle` steps, open and
    /// hold `open` steps, and back off upwards.
    fn put_down(&mut self, p: Vector, yaw: f32, settle: u32, open: u32) {
        self.approach(p + Vector::new(0.0, 0.0, 0.06), down(yaw, 0.0), CLOSE);
        self.go(p, down(yaw, 0.0), CLOSE, settle);
        self.set_gripper(OPEN, open);
        self.go(
            p + Vector::new(0.0, 0.0, self.tuning.retreat_height),
            down(yaw, 0.0),
            OPEN,
            30,
        );
    }

    /// Put the held block on block `j`, let go and back off.
    pub fn stack_on(&mut self, j: usize, yaw: f32) {
        let world = self.world;
        let held = self.held_block();
        let tcp = world.robot_obs();
        let below = held
            .map(|i| tcp[2] - world.block_pose(i).translation.z)
            .unwrap_or(0.0);
        let top = world.block_pose(j).translation;
        let hz = held.map(|i| world.block_half_extents(i)[2]).unwrap_or(0.02);
        let z = top.z + world.block_half_extents(j)[2] + hz + 0.006 + below;
        self.put_down(Vector::new(top.x, top.y, z), yaw, 3, 8);
    }

    /// Hook the closed hand behind the drawer's handle bar (opening) or in front of it
    /// (closing), move it fast past the threshold by `delta`, then lift away. Carrying a
    /// block (a place follows, which must start with the hand on nothing but the block), let
    /// go as soon as the drawer would coast past the threshold by itself.
    pub fn move_drawer(&mut self, delta: f32) {
        let h = self.frame("drawer_handle");
        let q = self.world.scene_obs()[1];
        let carried = self.carried_block();
        let carrying = carried.is_some();
        // An empty hand either way round; a carrying one as it was tuned (turned round, its
        // carried pulls left the block on the drawer more often: 10 more failed places).
        let mut r = if carrying {
            down(0.0, 0.0)
        } else {
            down(self.half_turn_near_wrist(0.0), 0.0)
        };
        let (side, travel) = if delta > 0.0 {
            (1.0, delta + 0.035)
        } else {
            (-1.0, (-delta + 0.035).min(q + 0.01))
        };
        let mut hook = Vector::new(h.x, h.y + side * 0.035, h.z + 0.002);
        let mut slow = 1;
        if let (Some(i), true) = (carried, delta > 0.0) {
            // A block in the hand hangs 1.1 cm below the fingertips: hook its lower centimetre
            // behind the bar, the fingers just over the bar's top, and pull. The fingers close
            // along x then, so only the block's other side must fit the room behind the bar
            // (CALVIN's: 5.8 cm; closing along y, block and fingers are 6.4 cm).
            if let Some((bar, room_y)) = self.drawer_bar(h) {
                let e = self.world.block_half_extents(i);
                let room = room_y - bar.max[1] - 0.006;
                let tips = self.desk.fingertips_below_tcp;
                let y = 0.5 * (bar.max[1] + room_y);
                let behind_bar = Vector::new(h.x, y, bar.max[2] + tips + 0.001);
                // The block's extent along y with the hand at yaw 0, as it lies in the hand.
                let rel = euler_from_quat(self.world.block_pose(i).rotation)[2]
                    - Planner::tcp_yaw(self.world);
                let along_y = 2.0 * (e[0] * rel.sin().abs() + e[1] * rel.cos().abs());
                if 2.0 * e[0].max(e[1]) <= room {
                    hook = behind_bar;
                    r = down(std::f32::consts::FRAC_PI_2, 0.0);
                    // Pulled at the bottom edge, the block turns in the grip when the drawer
                    // is yanked (4.2 kg to 0.45 m/s in two steps): pull at a third of the speed.
                    slow = 3;
                } else if along_y <= room {
                    // Too long to turn across the room, but narrow enough as it lies (the
                    // 4 cm side of the middle and big blocks): the hand at yaw 0 keeps the
                    // fingers over the bar's top and hooks the block's lower centimetre behind
                    // it. Lowered onto the handle instead, the block rested on the drawer and
                    // the hand dragged it open by friction, too unpredictably to let go of it
                    // cleanly: 1000 chains 4.923 -> 4.930, `--vary` 4.922 -> 4.931, `swapped`
                    // 4.793 -> 4.800 (places that start on the drawer: 8 of D's 10 gone, 7
                    // others, hooked, now start so).
                    hook = behind_bar;
                    slow = 3;
                }
            }
        }
        if !carrying && self.block_over_hand(hook) {
            // An empty hand lies along y here, its back end over the desk top: a block resting
            // there (pushed or turned at the drawer's end of the desk) was caught by the hand
            // on its way down and dragged into the opening drawer (3 of the 8 failed
            // `lift_pink_block_table` in the 1000 chains). Along x the hand keeps in front.
            r = down(self.half_turn_near_wrist(std::f32::consts::FRAC_PI_2), 0.0);
        }
        self.approach(hook + Vector::new(0.0, 0.0, 0.10), r, CLOSE);
        self.go(hook, r, CLOSE, 2);
        let pulled = hook - Vector::new(0.0, side * travel, 0.0);
        let retreat = Vector::new(0.0, 0.0, self.tuning.lift_height);
        let decel = self.tuning.drawer_decel;
        self.drive_part(
            1,
            delta,
            pulled,
            r,
            retreat,
            carrying.then_some(decel),
            slow,
            delta > 0.0,
        );
    }

    /// `yaw` or `yaw + π`, whichever is nearer the wrist's yaw now: the hand is the same
    /// either way round (a closed hand pushing a part, or a held block), and turning the
    /// other way drove the last wrist joint into its limit, where the IK lost the target
    /// (after a block turned left the hand stalled 30 cm above the open drawer's handle:
    /// all 7 failed `close_drawer` in the 1000 chains).
    fn half_turn_near_wrist(&self, yaw: f32) -> f32 {
        wrap_near(yaw, Planner::tcp_yaw(self.world), std::f32::consts::PI)
    }

    /// Whether a block on the desk top lies where a hand along y at `p` (its closing axis
    /// along y) reaches over the desk.
    fn block_over_hand(&self, p: Vector) -> bool {
        let d = self.desk;
        (0..self.world.num_blocks()).any(|i| {
            let c = self.world.block_pose(i).translation;
            let resting = c.z < d.top_z + self.world.block_half_extents(i)[2] + 0.01;
            d.on_desk_top(c.to_array())
                && resting
                && (c.x - p.x).abs() < self.half_x(i) + d.hand_half_width + 0.01
                && c.y - self.half_y(i) < p.y + d.hand_half_length + 0.01
        })
    }

    /// The drawer handle's bar (the drawer box holding the handle frame `h`) and the y where
    /// the room behind it ends (the front panel's face).
    fn drawer_bar(&self, h: Vector) -> Option<(playtable_sim::WorldBox, f32)> {
        let link = self.world.desk_frame_link("drawer_handle")?;
        let boxes = self.world.desk_link_boxes(link);
        let contains = |b: &playtable_sim::WorldBox| {
            (0..3).all(|k| b.min[k] - 1e-4 <= h[k] && h[k] <= b.max[k] + 1e-4)
        };
        let bar = *boxes.iter().find(|b| contains(b))?;
        // The nearest face behind the bar that spans the bar's middle.
        let room_y = boxes
            .iter()
            .filter(|b| b.min[1] > bar.max[1] && b.min[0] <= h.x && h.x <= b.max[0])
            .map(|b| b.min[1])
            .fold(f32::MAX, f32::min);
        (room_y < f32::MAX).then_some((bar, room_y))
    }

    /// Drive the hand to `end` (`slow` times slower than the tuned speed), moving part `joint`
    /// by `delta`, then back off by `retreat`. With `release` (the part's deceleration when
    /// let go), the hand leaves early, as soon as the part would coast past its goal by itself;
    /// `in_gap` as in [`Release`].
    #[allow(clippy::too_many_arguments)]
    fn drive_part(
        &mut self,
        joint: usize,
        delta: f32,
        end: Vector,
        r: Rotation,
        retreat: Vector,
        release: Option<f32>,
        slow: u32,
        in_gap: bool,
    ) {
        let (from, _) = self.end_pose();
        let along = (end - from).normalize_or_zero();
        self.go(end, r, CLOSE, 0);
        if let Some(w) = self.waypoints.last_mut() {
            w.steps *= slow;
        }
        if let Some(decel) = release {
            let q = self.world.scene_obs()[joint];
            self.release_last(Release {
                joint,
                goal: q + delta + delta.signum() * self.tuning.release_margin,
                dir: delta.signum(),
                decel,
                retreat,
                along,
                in_gap,
                untouched_past: None,
            });
        }
        self.go(end + retreat, r, CLOSE, 30);
    }

    /// Push the door by its handle's side by `delta`.
    pub fn move_door(&mut self, delta: f32) {
        self.push_door(delta, 0.0);
    }

    /// Push the door by its handle's side by `delta`, an empty hand aiming `past` (m) beyond
    /// the door's end.
    fn push_door(&mut self, delta: f32, past: f32) {
        let h = self.frame("door_handle");
        let r = down(std::f32::consts::FRAC_PI_2, 0.0);
        let side = if delta > 0.0 { 1.0 } else { -1.0 };
        let start = Vector::new(h.x + side * 0.045, h.y - 0.02, h.z);
        self.approach(start + Vector::new(0.0, 0.0, 0.10), r, CLOSE);
        self.go(start, r, CLOSE, 2);
        // Push the door all the way, so the compartment is fully open for the next grasp.
        // Carrying a block (a place follows, which must start with the hand on nothing but
        // the block), let go as soon as the door would coast past the threshold by itself:
        // on the 72 of D's 1000 chains with a lift, a slider move and a place, stopping the
        // hand 1.2 cm short gave avg len 3.49 (27 of 67 places after the move), letting go
        // by the predicted coast 4.25.
        let carrying = self.carried_block().is_some();
        let travel = if carrying {
            delta.abs() + 0.02
        } else {
            let q = self.world.scene_obs()[0];
            let [lo, hi] = self.world.part_ranges()[0];
            (if delta > 0.0 { hi - q } else { q - lo }) + past
        };
        let end = start - Vector::new(side * travel, 0.0, 0.0);
        let retreat = Vector::new(side * 0.03, -0.04, 0.10);
        let decel = self.tuning.door_decel;
        self.drive_part(
            0,
            delta,
            end,
            r,
            retreat,
            carrying.then_some(decel),
            1,
            false,
        );
    }

    /// Press the button with the closed fingers and rise.
    pub fn press_button(&mut self, yaw: f32) {
        let b = self.frame("button_top");
        let r = down(yaw, 0.0);
        self.approach(Vector::new(b.x, b.y, b.z + 0.08), r, CLOSE);
        self.go(Vector::new(b.x, b.y, b.z + 0.0), r, CLOSE, 8);
        self.go(Vector::new(b.x, b.y, b.z + 0.08), r, CLOSE, 30);
    }

    /// Slide the switch with the closed fingers, as a person would: up (`on`) by pushing the
    /// bar's front face from below, along its travel; down by pressing its back face from
    /// above. No grip: the bar has no knob to hold.
    pub fn flip_switch(&mut self, on: bool) {
        let h = self.frame("switch_handle");
        let r = down(std::f32::consts::FRAC_PI_2, 0.0);
        let slope = Vector::new(0.0, 0.5, 0.866);
        let normal = Vector::new(0.0, -0.866, 0.5);
        let [_, _, _, srange] = self.world.part_ranges();
        let q = self.world.scene_obs()[3];
        if on {
            // The fingertips 3.7 cm down the slope from the face and 1.5 cm nearer the
            // housing than the bar's middle: the fingers touch the face 4 cm above their
            // tips (CALVIN's fixture `switch` pushes from there and turns the bulb on).
            let start = h - slope * 0.037 - normal * 0.0145;
            self.approach(start + Vector::new(0.0, -0.035, 0.04), r, CLOSE);
            self.go(start + Vector::new(0.0, -0.035, 0.0), r, CLOSE, 0);
            self.go(start, r, CLOSE, 0);
            let push = srange[1] - q + 0.03;
            self.go(start + slope * push, r, CLOSE, 3);
            let end = start + slope * (push - 0.02);
            self.go(end, r, CLOSE, 0);
            self.go(end + Vector::new(0.0, -0.06, 0.06), r, CLOSE, 30);
        } else {
            // The fingertips on the bar's back face (3.2 cm up the slope from the front),
            // pressed down along the travel to just past its lower end.
            // The hand leans forward (0.6 rad): upright, the wrist over the switch's top end is
            // out of the arm's reach (measured: the hand stalled 12 cm short in x).
            let r = down(std::f32::consts::FRAC_PI_2, 0.6);
            let back = h + slope * 0.032;
            let start = back + slope * 0.01;
            self.approach(start + Vector::new(0.0, -0.04, 0.05), r, CLOSE);
            self.go(start, r, CLOSE, 0);
            let push = q - srange[0] + 0.02;
            self.go(back - slope * push, r, CLOSE, 3);
            self.go(
                back - slope * push + Vector::new(0.0, -0.04, 0.08),
                r,
                CLOSE,
                30,
            );
        }
    }

    /// The commanded wrist yaw.
    pub fn tcp_yaw(world: &playtable_sim::World) -> f32 {
        use playtable_sim::math::quat_from_euler;
        euler_from_quat(quat_from_euler(world.robot.target_euler))[2]
    }
}
