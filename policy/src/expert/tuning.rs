//! [`ExpertTuning`]: every number of the scripted expert's motion that is a choice rather than
//! the desk's geometry, with its default and why (rapier's `IntegrationParameters` is the
//! pattern). The defaults are the values the expert's pinned results were measured with.

/// How the scripted expert moves. `ExpertTuning::default()` is what `scripted` uses.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpertTuning {
    /// Height (TCP z, m) at which the hand travels between places (default 0.60).
    pub travel_z: f32,
    /// Largest TCP move per control step along a planned path, m (default 0.015).
    pub speed: f32,
    /// Largest wrist turn per control step along a planned path, rad (default 0.06).
    pub turn_speed: f32,
    /// How far above a block's centre the hand comes down from, m (default 0.10).
    pub approach_height: f32,
    /// How far below its centre's height (plus this) the closed fingers grip a block, m
    /// (default 0.004 above the centre).
    pub grip_above_centre: f32,
    /// How high a lifted block is carried above where it was gripped, m (default 0.12).
    pub lift_height: f32,
    /// How high the hand backs off after letting go, m (default 0.10).
    pub retreat_height: f32,
    /// How high above its resting height a rotated block is let go, m (default 0.02): the
    /// check passes when it lands, with the fingers already off it.
    pub drop: f32,
    /// How far a push slides a block along x, m (default 0.125; the check wants 0.1). A push
    /// that would meet something standing on the desk top stops short of it when that is
    /// still far enough.
    pub push_distance: f32,
    /// How far a rotation turns the wrist, rad (default 1.45; the check wants 60°).
    pub rotate_turn: f32,
    /// Room kept, beyond the needed clearances, up to which a cabinet place prefers more
    /// room over staying near the scene's spot, m (default 0.02).
    pub place_slack: f32,
    /// Margin kept between a finger's place beside a block and the next block, m (default
    /// 0.025: a finger is 2 cm wide, plus 5 mm).
    pub finger_margin: f32,
    /// How far past a part's threshold a let-go part is predicted to coast, m (default 0.01:
    /// at 0.005 a drawer pulled by a carrying hand stopped a few millimetres short of its
    /// threshold in 28 of 71 such openings in the 1000 chains, and the pull the hand then
    /// finished with the block still on the drawer failed the next place; 0.01 and 0.0125
    /// leave 10, 0.015 21).
    pub release_margin: f32,
    /// The door's deceleration when let go, m per control step² (default 0.003: 4 N of
    /// brake on 1.54 kg is 2.6 m/s², measured 0.003 m/step² after the hand stops).
    pub door_decel: f32,
    /// The drawer's (4 N on 4.2 kg: measured 0.00105 m/step²), taken a little higher so the
    /// hand lets go a little later (default 0.0013).
    pub drawer_decel: f32,
    /// A block's deceleration sliding on the desk when the hand stops pushing it, m per
    /// control step² (default 0.005: measured 0.0046, a block let go at 6.8 mm/step coasting
    /// 5 mm; taken a little higher so the hand stops a little later).
    pub block_decel: f32,
    /// Fresh plans per subtask after the first one ran out without success (a missed grasp,
    /// a block that slid; default 3).
    pub max_replans: u32,
    /// A lift from the cabinet waits, before anything is planned, while the door still moves
    /// faster than this (m per control step; default 0.001): after a slider move the door
    /// coasts on for several steps (a door let go at 0.12 m came to rest at 0.06), and a
    /// plan to push it clear of the compartment, made from where it was, pushed where it no
    /// longer was.
    pub settle_speed: f32,
    /// Longest such wait, in control steps (default 15).
    pub max_settle_steps: u32,
}

impl Default for ExpertTuning {
    fn default() -> Self {
        ExpertTuning {
            travel_z: 0.60,
            speed: 0.015,
            turn_speed: 0.06,
            approach_height: 0.10,
            grip_above_centre: 0.004,
            lift_height: 0.12,
            retreat_height: 0.10,
            drop: 0.02,
            push_distance: 0.125,
            rotate_turn: 1.45,
            place_slack: 0.02,
            finger_margin: 0.025,
            release_margin: 0.01,
            door_decel: 0.003,
            drawer_decel: 0.0013,
            block_decel: 0.005,
            max_replans: 3,
            settle_speed: 0.001,
            max_settle_steps: 15,
        }
    }
}
