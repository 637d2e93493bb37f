//! Pushing a block along the desk top: the closed fingers slide it on its surface and stop
//! so that it coasts over the check's threshold untouched, going round the button's pad.

use rapier3d::math::Vector;

use super::plan::{Planner, Release, CLOSE};
use super::{down, wrap_near};

/// How far the closed fingers reach from the TCP along the hand's closing axis (two 12 mm
/// fingers pressed together) and across it (a finger is 2 cm wide): the robot's, in m.
const FINGERS_HALF_ALONG: f32 = 0.012;
const FINGERS_HALF_ACROSS: f32 = 0.01;
/// Room (m) by which a pushed block's path must miss what stands on the desk top, so that
/// a block slid clear of it by a push that fell a few mm short is not pushed again.
const OBSTACLE_ROOM: f32 = 0.003;
/// Room (m) a block slid behind the button's pad keeps from the pad and the door's edge.
const PUSH_BAND_ROOM: f32 = 0.008;
/// Room (m) a shortened push keeps from what it stops short of: the big block lying across
/// x in the table slot beside the button's pad can go 10.6 mm past the check's 10 cm before
/// it meets the pad, so this is small.
const PUSH_STOP_ROOM: f32 = 0.003;
/// How much farther than the check wants a shortened push must still go (m).
const PUSH_SHORT_MARGIN: f32 = 0.008;
/// How far past the check's threshold a pushed block is let coast to (m): at full speed
/// (15 mm a step) it is predicted to coast 22.5 mm, so the hand stops 1.5-16.5 mm before the
/// threshold, and a block that coasts up to a quarter less still crosses (2 mm: 11 of 77 left
/// pushes stopped 0-6 mm short in 1000 chains).
const PUSH_RELEASE_MARGIN: f32 = 0.006;
/// The last part of a push (m), made at full speed so the block coasts over the threshold
/// (reached a few cm before it: the servo takes about two steps to speed up).
const PUSH_FAST: f32 = 0.08;
/// Room between the closed fingers and a block's face where a push starts (m).
const PUSH_GAP: f32 = 0.01;
/// How far above the surface a pushed block rests on the fingertips slide (m).
const PUSH_TIP_CLEARANCE: f32 = 0.006;

impl Planner<'_> {
    /// Push block `i` along x, by more than `dx` (signed, the check's), sliding it on its
    /// surface with the closed fingers against its side (issue #16 item 7: carrying it 2 cm
    /// up passed the check in 11 of 62 pushes with the block in the air, its corner on the
    /// button's pad). Something standing on the desk top in the way (the button's pad) is
    /// met by a shorter push when that still moves the block far enough; otherwise this plan
    /// only slides the block back (+y) into the room between the pad and the door's lower
    /// edge, and the next plan (the subtask is not done when this one runs out) pushes it
    /// along x from there.
    pub fn push(&mut self, i: usize, dx: f32) {
        let c = self.world.block_pose(i).translation;
        let (hx, hy) = (self.half_x(i), self.half_y(i));
        let sign = dx.signum();
        let distance = self.tuning.push_distance;
        let to_x = c.x + sign * distance;
        let (lo, hi) = (c.x.min(to_x) - hx, c.x.max(to_x) + hx);
        let blocking = self.desk.top_obstacles.iter().find(|b| {
            b.min[0] < hi + OBSTACLE_ROOM
                && b.max[0] > lo - OBSTACLE_ROOM
                && b.min[1] < c.y + hy + OBSTACLE_ROOM
                && b.max[1] > c.y - hy - OBSTACLE_ROOM
        });
        // The hand stops before the block crosses the check's threshold and lets it slide
        // over by itself: the next subtask starts with the block free (a push_into_drawer
        // right after a push needs it untouched; 11 of 136 failed on CALVIN's list).
        let goal = c.x + dx + sign * PUSH_RELEASE_MARGIN;
        let Some(b) = blocking else {
            self.slide(i, Vector::X * sign, distance, Some((goal, c.x + dx)));
            return;
        };
        // How far it slides before it would touch the obstacle.
        let short = if sign < 0.0 {
            c.x - hx - b.max[0]
        } else {
            b.min[0] - (c.x + hx)
        } - PUSH_STOP_ROOM;
        let behind = b.max[1] + hy + PUSH_BAND_ROOM;
        let room_behind = behind + hy + PUSH_BAND_ROOM <= self.desk.door_plate_y;
        if short > dx.abs() + PUSH_SHORT_MARGIN || !room_behind {
            // Far enough short of it (or nowhere else to go: the subtask fails honestly).
            self.slide(
                i,
                Vector::X * sign,
                short.min(distance),
                Some((goal, c.x + dx)),
            );
        } else {
            self.slide(i, Vector::Y, behind - c.y, None);
        }
    }

    /// Slide block `i` by `distance` along the horizontal unit `dir`: the closed fingers,
    /// the hand lying along x, come down beside the block's far side from `dir` just above
    /// the surface it rests on, push it through at half speed and back off upwards. With
    /// `release` (an x the block must pass, and the check's threshold, which it must not
    /// cross still touched), the hand stops as soon as the block would slide past it by
    /// itself.
    pub(super) fn slide(
        &mut self,
        i: usize,
        dir: Vector,
        distance: f32,
        release: Option<(f32, f32)>,
    ) {
        use std::f32::consts::{FRAC_PI_2, PI};
        let c = self.world.block_pose(i).translation;
        let along_x = dir.x.abs() > dir.y.abs();
        // The closed fingers lie along the hand's closing axis (x here).
        let (half, fingers) = if along_x {
            (self.half_x(i), FINGERS_HALF_ALONG)
        } else {
            (self.half_y(i), FINGERS_HALF_ACROSS)
        };
        let standoff = half + fingers + PUSH_GAP;
        let bottom = c.z - self.world.block_half_extents(i)[2];
        let z = bottom + self.desk.fingertips_below_tcp + PUSH_TIP_CLEARANCE;
        let start = Vector::new(c.x - dir.x * standoff, c.y - dir.y * standoff, z);
        let r = down(wrap_near(FRAC_PI_2, Planner::tcp_yaw(self.world), PI), 0.0);
        let t = self.tuning;
        self.approach(start + Vector::new(0.0, 0.0, t.approach_height), r, CLOSE);
        self.go_slow(start, r, CLOSE, 0);
        let end = start + dir * (distance + PUSH_GAP);
        match release {
            None => self.go_slow(end, r, CLOSE, 2),
            Some(_) => {
                // At half speed into contact, then at full speed: the block must be predicted
                // to coast more than a step's travel plus the margin for the hand to stop
                // before it crosses (at half speed it coasts 5 mm, less than 7.5 mm a step).
                let run_up = (distance + PUSH_GAP - PUSH_FAST).max(0.0);
                self.go_slow(start + dir * run_up, r, CLOSE, 0);
                self.go(end, r, CLOSE, 2);
            }
        }
        // Back off the block's face as the hand rises: its edge would lift with the fingertips.
        let retreat = Vector::new(0.0, 0.0, t.retreat_height) - dir * PUSH_GAP;
        if let Some((goal, threshold)) = release {
            self.release_last(Release {
                joint: 6 + 6 * i,
                goal,
                dir: dir.x.signum(),
                decel: t.block_decel,
                retreat,
                along: Vector::ZERO,
                in_gap: false,
                untouched_past: Some(threshold),
            });
        }
        self.go(end + retreat, r, CLOSE, 0);
    }
}
