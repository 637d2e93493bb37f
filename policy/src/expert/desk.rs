//! [`DeskGeometry`]: where the expert's plans must keep the hand clear of the desk, or may
//! put blocks, read from the world it plans in.

use playtable_sim::World;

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
    /// The cabinet side walls' inner faces (±x).
    pub cabinet_inner_x: f32,
    /// Half the door plate's width around its handle (x).
    pub door_half_width: f32,
    /// From the drawer's inside frame to the inner face of its front wall (y).
    pub drawer_inside_half_y: f32,
    /// Where (y) a block pushed off the desk top is let go over the open drawer.
    pub drawer_drop_y: f32,
    /// How far from the drawer's middle (x) a block may be let go and still leave room for
    /// the fingers beside it: the inner walls are 15.5 cm out, a finger reaches 5.2 cm from
    /// the hand.
    pub drawer_free_x: f32,
    /// Above this height (z) a block lies on the desk top, not in the drawer.
    pub desk_top_z: f32,
    /// Above this height (z) a block under the roof lies on the shelf.
    pub shelf_z: f32,
    /// The open gripper's width between the fingers.
    pub gripper_open: f32,
    /// Half the hand's length along its closing axis (the Panda hand is 20 cm across).
    pub hand_half_length: f32,
}

impl DeskGeometry {
    /// The geometry of the world's desk and hand.
    pub fn of(world: &World) -> DeskGeometry {
        let _ = world;
        DeskGeometry {
            front_y: -0.18,
            lane_y: -0.06,
            roof_y: 0.02,
            deep_grip_y: 0.115,
            cabinet_inner_x: 0.42,
            door_half_width: 0.14,
            drawer_inside_half_y: 0.0975,
            drawer_drop_y: -0.27,
            drawer_free_x: 0.08,
            desk_top_z: 0.45,
            shelf_z: 0.44,
            gripper_open: 0.08,
            hand_half_length: 0.1,
        }
    }

    /// Whether a block centred at `p` lies on the desk top (not in the cabinet or drawer).
    pub fn on_desk_top(&self, p: [f32; 3]) -> bool {
        p[1] < 0.0 && p[1] > self.front_y && p[2] > self.desk_top_z
    }

    /// Whether a block centred at `p` lies on the shelf under the cabinet's roof.
    pub fn on_shelf(&self, p: [f32; 3]) -> bool {
        p[1] > self.roof_y && p[2] > self.shelf_z
    }
}
