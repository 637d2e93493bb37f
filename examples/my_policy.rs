//! Plugging your own policy into playtable's evaluation, without touching playtable's code.
//!
//! Run it with `cargo run --release --example my_policy`. The policy below only knows how to
//! press the button: it drives the TCP over the button with relative actions (CALVIN's default
//! action space), presses, and lets go. A learned model would replace `step`.

#![allow(clippy::print_stdout)]

use playtable::eval::Evaluator;
use playtable::policy::{Observation, Policy};
use playtable::sim::{Action, Scene};

/// Presses the button whatever it is asked; the lamp tasks succeed, the others fail.
#[derive(Default)]
struct ButtonPresser {
    t: u32,
}

impl Policy for ButtonPresser {
    fn reset(&mut self) {
        self.t = 0;
    }

    fn step(&mut self, obs: &Observation<'_>, _instruction: &str) -> Action {
        self.t += 1;
        // Where the button is, from the scene file (a learned policy would see it in images).
        let button = obs
            .world
            .desk_link_pose("button_top")
            .map(|p| p.translation.to_array())
            .unwrap_or([0.0; 3]);
        let tcp = &obs.robot_obs[0..3];
        let above = if self.t < 45 {
            0.06
        } else if self.t < 60 {
            -0.012
        } else {
            0.08
        };
        let target = [button[0], button[1], button[2] + above];
        // Relative actions are normalized: ±1 is ±2 cm per step.
        let mut a = [0.0f32; 7];
        for k in 0..3 {
            a[k] = ((target[k] - tcp[k]) / 0.02).clamp(-1.0, 1.0);
        }
        a[6] = -1.0; // a closed hand presses better
        Action::CartesianRel(a)
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let outcome = Evaluator::new(Scene::load("D")?, "D")
        .policy("button_presser", |_chain| {
            Ok(Box::new(ButtonPresser::default()))
        })
        .chains(20)
        .jobs(2)
        .run()?;
    let s = &outcome.report.scores;
    println!("avg len {:.3} over {} chains", s.avg_len, s.chains);
    for (task, t) in &s.per_task {
        if t.success > 0 {
            println!("  {task}: {} / {}", t.success, t.attempts);
        }
    }
    Ok(())
}
