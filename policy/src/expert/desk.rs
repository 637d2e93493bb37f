//! [`DeskGeometry`]: where the expert's plans must keep the hand clear of the desk, or may
//! put blocks, measured in the world it plans in: from the scene's surfaces, the desk's
//! collision boxes and rays against its fixed `base_link`, and the part frames the desk
//! format names (`door_handle`, `drawer_inside`). No desk's numbers are written here, so the
//! same expert works on any desk the scene format can describe.

use playtable_sim::scene::SurfaceConfig;
use playtable_sim::{World, WorldBox};

/// Half the Panda hand's length along its closing axis (its 20 cm across): the robot's, not
/// the desk's.
const HAND_HALF_LENGTH: f32 = 0.1;
/// Half the Panda hand's width across its closing axis (its 5 cm): the robot's.
const HAND_HALF_WIDTH: f32 = 0.025;
/// How far the finger pads reach below the TCP (m): the robot's (pads to hand z 0.153, the TCP
/// at 0.14), not the desk's.
const FINGERTIPS_BELOW_TCP: f32 = 0.013;
/// Room kept between the deepest grasp in the cabinet and its back wall (m): 4.5 cm keeps
/// the hand clear of the wall and of what stands on it (measured in scene D).
const BACK_WALL_ROOM: f32 = 0.045;
/// Room kept in front of the door's plate for the lane the hand crosses in (m).
const LANE_ROOM: f32 = 0.04;
/// How far past the desk's front face a block pushed off the top is let go over the drawer.
const DROP_PAST_FRONT: f32 = 0.09;
/// Room a block in the drawer needs from a side wall's inner face for a finger beside it
/// (m): a finger reaches 5.2 cm from the hand's centre, plus the block's half side and room.
const DRAWER_WALL_ROOM: f32 = 0.097;

/// The desk and hand geometry the expert's skills plan around. Lengths in metres, world
/// frame. The part frames (handles, button, switch, drawer inside) are read from the world
/// at every plan; these are the fixed shapes around them.
#[derive(Debug, Clone, PartialEq)]
pub struct DeskGeometry {
    /// The desk top's front face (y): the open drawer slides out from under it.
    pub front_y: f32,
    /// The lane (y) in front of the cabinet along which the hand crosses: the door's top
    /// edge is higher than the fingers at travel height.
    pub lane_y: f32,
    /// Past this y a block is under the cabinet's roof: the hand must lie along x there.
    pub roof_y: f32,
    /// The deepest y a grasp in the cabinet aims at: blocks pushed back are gripped by their
    /// front part, clear of the back wall and what stands on it.
    pub deep_grip_y: f32,
    /// The cabinet side walls' inner faces (x, left then right).
    pub cabinet_x: [f32; 2],
    /// The cabinet back wall's inner face (y).
    pub cabinet_back_y: f32,
    /// Half the door plate's width around its handle (x).
    pub door_half_width: f32,
    /// From the drawer's inside frame to the inner face of its front wall (y).
    pub drawer_inside_half_y: f32,
    /// Where (y) a block pushed off the desk top is let go over the open drawer.
    pub drawer_drop_y: f32,
    /// How far from the drawer's middle (x) a block may be let go and still leave room for
    /// the fingers beside it.
    pub drawer_free_x: f32,
    /// Above this height (z) a block lies on the desk top, not in the drawer.
    pub desk_top_z: f32,
    /// Above this height (z) a block under the roof lies on the shelf.
    pub shelf_z: f32,
    /// The open gripper's width between the fingers.
    pub gripper_open: f32,
    /// Half the hand's length along its closing axis.
    pub hand_half_length: f32,
    /// Half the hand's width across its closing axis.
    pub hand_half_width: f32,
    /// How far the finger pads reach below the TCP.
    pub fingertips_below_tcp: f32,
    /// The front edge (y) of the door plate's lowest part: a block on the desk top in front
    /// of the door must stay short of it.
    pub door_plate_y: f32,
    /// The desk top's surface height (z).
    pub top_z: f32,
    /// The fixed desk's boxes standing on the desk top (the button's pad): a block slid
    /// along the top stops against them.
    pub top_obstacles: Vec<WorldBox>,
}

/// The centre of a surface's sampling box (z: the height of a block's centre resting there).
fn centre(s: &SurfaceConfig) -> [f32; 3] {
    [
        0.5 * (s.min[0] + s.max[0]),
        0.5 * (s.min[1] + s.max[1]),
        s.min[2],
    ]
}

/// Boxes that overlap or touch merged into their bounding box, until none do: the pieces of
/// one obstacle (the button's housing is a ring of 12 boxes) become one.
fn merge_touching(mut boxes: Vec<WorldBox>) -> Vec<WorldBox> {
    let touch =
        |a: &WorldBox, b: &WorldBox| (0..3).all(|k| a.min[k] <= b.max[k] && b.min[k] <= a.max[k]);
    let mut merged = true;
    while merged {
        merged = false;
        'outer: for i in 0..boxes.len() {
            for j in i + 1..boxes.len() {
                if touch(&boxes[i], &boxes[j]) {
                    let b = boxes.swap_remove(j);
                    let a = &mut boxes[i];
                    for k in 0..3 {
                        a.min[k] = a.min[k].min(b.min[k]);
                        a.max[k] = a.max[k].max(b.max[k]);
                    }
                    merged = true;
                    break 'outer;
                }
            }
        }
    }
    boxes
}

fn width(b: &WorldBox) -> f32 {
    b.max[0] - b.min[0]
}

impl DeskGeometry {
    /// The geometry of the world's desk and hand; `None` when the desk lacks a piece the
    /// expert plans around (a `table` surface with the desk top under it, a shelf with side
    /// and back walls, a door carrying `door_handle`, a drawer carrying `drawer_inside`).
    pub fn of(world: &World) -> Option<DeskGeometry> {
        let surfaces = &world.scene.surfaces;
        let table = centre(surfaces.get("table")?);
        // The desk top: the base_link box under the table surface's centre, the highest one
        // below the blocks resting there.
        let inside_xy = |b: &WorldBox, p: [f32; 3]| {
            b.min[0] <= p[0] && p[0] <= b.max[0] && b.min[1] <= p[1] && p[1] <= b.max[1]
        };
        let base = world.desk_link_boxes("base_link");
        let top = base
            .iter()
            .filter(|b| inside_xy(b, table) && b.max[2] <= table[2])
            .max_by(|a, b| a.max[2].total_cmp(&b.max[2]))
            .copied()?;
        // Boxes resting on the top within its footprint and rising above it by more than a
        // slid block's bottom could ride over.
        let top_obstacles = base
            .iter()
            .filter(|b| {
                (b.min[2] - top.max[2]).abs() < 0.002
                    && b.max[2] > top.max[2] + 0.003
                    && b.min[0] < top.max[0]
                    && b.max[0] > top.min[0]
                    && b.min[1] < top.max[1]
                    && b.max[1] > top.min[1]
            })
            .copied()
            .collect();
        let top_obstacles = merge_touching(top_obstacles);

        // The shelf, between the two compartments' surfaces, and its walls: rays along the
        // shelf just above it, at the compartments' back edge, against the fixed desk.
        let left = surfaces.get("slider_left")?;
        let right = surfaces.get("slider_right")?;
        let (l, r) = (centre(left), centre(right));
        let shelf_top = l[2].min(r[2]);
        let mid_x = 0.5 * (l[0] + r[0]);
        let back_edge = left.max[1].max(right.max[1]);
        let low = shelf_top + 0.01;
        let wall = |dir: f32| {
            world
                .desk_link_ray("base_link", [mid_x, back_edge, low], [dir, 0.0, 0.0], 2.0)
                .map(|h| h.point[0])
        };
        let cabinet_x = [wall(-1.0)?, wall(1.0)?];
        let back = world
            .desk_link_ray("base_link", [mid_x, l[1], low], [0.0, 1.0, 0.0], 2.0)?
            .point[1];

        // The door: its plate is its widest box.
        let door = world.desk_link_boxes(world.desk_frame_link("door_handle")?);
        let plate = door.iter().max_by(|a, b| width(a).total_cmp(&width(b)))?;
        let door_front = door.iter().map(|b| b.min[1]).fold(f32::MAX, f32::min);

        // The drawer: its front wall is the widest box wholly in front of the inside frame,
        // its side walls the boxes across the inside frame's y that are longer along y.
        let inside = world.desk_link_pose("drawer_inside").ok()?.translation;
        let drawer = world.desk_link_boxes(world.desk_frame_link("drawer_inside")?);
        let widest = drawer.iter().map(width).fold(0.0, f32::max);
        let front_wall = drawer
            .iter()
            .filter(|b| b.max[1] < inside.y && width(b) > 0.5 * widest)
            .max_by(|a, b| a.max[1].total_cmp(&b.max[1]))?;
        let inner_half = drawer
            .iter()
            .filter(|b| b.min[1] < inside.y && inside.y < b.max[1])
            .filter(|b| width(b) < b.max[1] - b.min[1] && width(b) < 0.5 * widest)
            .map(|b| {
                if b.min[0] > inside.x {
                    b.min[0] - inside.x
                } else {
                    inside.x - b.max[0]
                }
            })
            .fold(f32::MAX, f32::min);
        if inner_half == f32::MAX {
            return None;
        }

        Some(DeskGeometry {
            front_y: top.min[1],
            lane_y: door_front - LANE_ROOM,
            roof_y: top.max[1],
            deep_grip_y: back - BACK_WALL_ROOM,
            cabinet_x,
            cabinet_back_y: back,
            door_half_width: 0.5 * width(plate),
            drawer_inside_half_y: inside.y - front_wall.max[1],
            drawer_drop_y: top.min[1] - DROP_PAST_FRONT,
            drawer_free_x: inner_half - DRAWER_WALL_ROOM,
            // Blocks on the desk top rest with their centres at the table surface's height;
            // in the drawer they are lower by the drawer's depth.
            desk_top_z: table[2] - 0.01,
            shelf_z: shelf_top - 0.02,
            gripper_open: world.scene.robot.control.gripper_open_width,
            hand_half_length: HAND_HALF_LENGTH,
            hand_half_width: HAND_HALF_WIDTH,
            fingertips_below_tcp: FINGERTIPS_BELOW_TCP,
            door_plate_y: plate.min[1],
            top_z: top.max[2],
            top_obstacles,
        })
    }

    /// Whether a block centred at `p` lies on the desk top (not in the cabinet or drawer).
    pub fn on_desk_top(&self, p: [f32; 3]) -> bool {
        p[1] < self.roof_y && p[1] > self.front_y && p[2] > self.desk_top_z
    }

    /// Whether a block centred at `p` lies on the shelf under the cabinet's roof.
    pub fn on_shelf(&self, p: [f32; 3]) -> bool {
        p[1] > self.roof_y && p[2] > self.shelf_z
    }
}
