//! Where a carried block goes: the free part of the open drawer's floor, or a spot in the
//! open cabinet compartment that leaves the fingers room to take it, and any block already
//! there, out again.

use rapier3d::math::Vector;

use super::plan::Planner;

/// Room kept between a block put in front of another on the shelf and that one's front face
/// (m): the fingers gripping either close along x and are 2 cm wide along y, so they miss it.
const FRONT_GAP: f32 = 0.007;

impl Planner<'_> {
    /// The middle of the part of the drawer's floor that is out from under the desk top: a
    /// drawer just past the threshold shows only 10 cm of it, and its centre is still under
    /// the top. Block centre height.
    pub fn drawer_spot(&self) -> Vector {
        let p = self.frame("drawer_inside");
        let front_wall = p.y - self.desk.drawer_inside_half_y;
        let y = p.y.min(0.5 * (front_wall + self.desk.front_y - 0.005));
        Vector::new(p.x, y, p.z + 0.02 + 0.012)
    }

    /// A spot for the held block in the open compartment (the one the door leaves free).
    ///
    /// The open compartment may hold a block already, and the door's plate may cover part of
    /// it. Both blocks must later be gripped with the hand along x, a finger on either side:
    /// keep the fingers' room between them and the door's room from the plate, and within
    /// that stay nearest the usual spot. (Taking the spot farthest from both put the small
    /// block at the shelf's ends, against the side walls or 6 mm from the other block: 16 of
    /// 17 failed lifts of the blue block from the cabinet in 1000 chains followed the
    /// expert's own place.)
    pub fn cabinet_spot(&self) -> Vector {
        let world = self.world;
        let desk = self.desk;
        let t = self.tuning;
        let held = self.held_block();
        let door_left = world.scene_obs()[0] > 0.5 * world.part_ranges()[0][1];
        let name = if door_left {
            "slider_right"
        } else {
            "slider_left"
        };
        // The scene's evaluation spot of that compartment, else its surface's centre.
        let p = match (world.scene.eval.as_ref(), world.scene.surfaces.get(name)) {
            (Some(e), _) if door_left => e.slider_right,
            (Some(e), _) => e.slider_left,
            (None, Some(s)) => [
                0.5 * (s.min[0] + s.max[0]),
                0.5 * (s.min[1] + s.max[1]),
                s.min[2],
            ],
            (None, None) => return self.end_pose().0,
        };
        let on_shelf: Vec<usize> = (0..world.num_blocks())
            .filter(|&i| Some(i) != held)
            .filter(|&i| desk.on_shelf(world.block_pose(i).translation.to_array()))
            .collect();
        let others: Vec<(f32, f32)> = on_shelf
            .iter()
            .map(|&i| (world.block_pose(i).translation.x, self.half_x(i)))
            .collect();
        let held_half = held.map(|i| self.half_x(i)).unwrap_or(0.02);
        // Room kept between a finger's place beside a block and the next block: from a
        // block's centre, half the open gripper, a finger and a margin, beyond the wider of
        // the two blocks' half extents.
        let finger_room = desk.gripper_open / 2.0 + t.finger_margin;
        // Room kept between a placed block and the door's plate: the hand, which lies along
        // x there, is 20 cm long and the plate slopes back over the shelf, so a hand within
        // its half-length of the plate is pushed back against the cabinet's back wall with
        // the block (then neither can be lifted out again).
        let door_room = desk.hand_half_length + 0.01;
        let mut x = p[0];
        let mut y = p[1];
        if let Some(b) = world.scene.surfaces.get(name) {
            let door_x = self.frame("door_handle").x;
            // How much room is left over at x (negative: too little).
            let slack = |x: f32| {
                let to_blocks = others
                    .iter()
                    .map(|&(o, half)| (x - o).abs() - half.max(held_half) - finger_room)
                    .fold(f32::MAX, f32::min);
                to_blocks.min((x - door_x).abs() - desk.door_half_width - door_room)
            };
            // Within the sampling box: past it the block can end on the cabinet floor beside
            // the shelf (21 of 35 failed places in 1000 chains with 3 cm either side). And
            // the hand, which lies along x under the roof, must not reach the cabinet's side
            // walls, or the block cannot be picked up again.
            let lo = b.min[0].max(desk.cabinet_x[0] + desk.hand_half_length + 0.01);
            let hi = b.max[0].min(desk.cabinet_x[1] - desk.hand_half_length - 0.01);
            // The x in [lo, hi] (5 mm steps) with the most room up to the slack, then
            // nearest the spot.
            let pick = |room: &dyn Fn(f32) -> f32| {
                let score = |c: f32| (room(c).min(t.place_slack), -(c - p[0]).abs());
                let mut best = p[0].clamp(lo, hi.max(lo));
                let mut c = lo;
                while c <= hi + 0.0001 {
                    if score(c) > score(best) {
                        best = c;
                    }
                    c += 0.005;
                }
                best
            };
            x = pick(&slack);
            if slack(x) < 0.0 {
                // No room beside the block already there (one at the spot leaves none in D):
                // put this one in front of it, at the sampling box's front edge less 5 mm
                // (1000 chains: lifts of the blue block from the cabinet 149/166 ->
                // 163/166), or further forward, so that the held block, as it is carried,
                // keeps `FRONT_GAP` from the front face of every block on the shelf it
                // would meet; its centre stays over the shelf. (A block at the spot lying
                // along y reaches 2.5 cm nearer than one along x: the held block came down
                // on its front edge, tipped onto its side and stopped the next lift, chains
                // 614 and 952 of CALVIN's list.) Nearer the front it can stand where the
                // door's plate, sloping back over the shelf, sweeps it when the door slides
                // over it (chain 670): of the two, a tipped block fails more chains (on
                // CALVIN's list, `--vary` and `swapped`: 8 gained, 4 lost).
                x = pick(&|c: f32| (c - door_x).abs() - desk.door_half_width - door_room);
                let held_half_y = held.map(|i| self.half_y(i)).unwrap_or(0.02);
                let front = on_shelf
                    .iter()
                    .filter(|&&i| {
                        (world.block_pose(i).translation.x - x).abs() < self.half_x(i) + held_half
                    })
                    .map(|&i| world.block_pose(i).translation.y - self.half_y(i))
                    .fold(f32::MAX, f32::min);
                y = (b.min[1] - 0.005)
                    .min(front - held_half_y - FRONT_GAP)
                    .max(desk.roof_y + 0.002);
            }
        }
        Vector::new(x, y, p[2] + 0.008)
    }
}
