//! Resets, determinism and contact snapshots.

// Tests report measured numbers.
#![allow(clippy::print_stdout, clippy::print_stderr)]

use playtable_sim::chains::{EVAL_ROBOT_OBS, FIRST_EVAL_SCENE_OBS};
use playtable_sim::{Action, BodyRef, Scene, World};
use std::f32::consts::FRAC_PI_2;

fn world() -> World {
    World::new(&Scene::load("D").expect("scene D")).expect("world D")
}

#[test]
fn reset_from_vectors_reproduces_them() {
    let mut w = world();
    w.reset_from_obs(&EVAL_ROBOT_OBS, &FIRST_EVAL_SCENE_OBS)
        .unwrap();
    let r = w.robot_obs();
    for k in 0..15 {
        assert!(
            (r[k] - EVAL_ROBOT_OBS[k]).abs() < 2e-3,
            "robot_obs[{k}] {} vs {}",
            r[k],
            EVAL_ROBOT_OBS[k]
        );
    }
    let s = w.scene_obs();
    for k in 0..24 {
        // Blocks settle by up to about 1 mm after the reset's physics step, as in CALVIN.
        assert!(
            (s[k] - FIRST_EVAL_SCENE_OBS[k]).abs() < 2e-3,
            "scene_obs[{k}] {} vs {}",
            s[k],
            FIRST_EVAL_SCENE_OBS[k]
        );
    }
    // The blocks rest where they were put: red and pink on the shelf, blue on the desk top.
    let snap = w.snapshot();
    let on = |i: usize, link: &str| {
        snap.blocks[i]
            .contacts
            .iter()
            .any(|c| c.body == BodyRef::Desk && c.link == link)
    };
    assert!(
        on(0, "plank_link"),
        "red contacts {:?}",
        snap.blocks[0].contacts
    );
    assert!(
        on(1, "base_link"),
        "blue contacts {:?}",
        snap.blocks[1].contacts
    );
    assert!(
        on(2, "plank_link"),
        "pink contacts {:?}",
        snap.blocks[2].contacts
    );
    assert!(
        snap.robot_contacts.is_empty(),
        "robot touches {:?}",
        snap.robot_contacts
    );
}

#[test]
fn a_block_in_the_open_drawer_rests_on_the_drawer() {
    let mut w = world();
    let mut s = FIRST_EVAL_SCENE_OBS;
    // Drawer open (0.22): its floor top is at z 0.341, centre x 0.18, y -0.22 - 0.06.
    s[12..18].copy_from_slice(&[0.18, -0.28, 0.362, 0.0, 0.0, FRAC_PI_2]);
    w.reset_from_obs(&EVAL_ROBOT_OBS, &s).unwrap();
    for _ in 0..10 {
        w.step(&Action::hold());
    }
    let snap = w.snapshot();
    let blue = &snap.blocks[1];
    assert!(
        blue.contacts.iter().any(|c| c.link == "drawer_link"),
        "blue contacts {:?}",
        blue.contacts
    );
    assert!(
        blue.position[2] > 0.35 && blue.position[2] < 0.37,
        "blue z {}",
        blue.position[2]
    );
}

#[test]
fn random_resets_are_seeded_and_collision_free() {
    let mut a = world();
    let mut b = world();
    a.reset_random(7).unwrap();
    b.reset_random(7).unwrap();
    assert_eq!(a.state_hash(), b.state_hash());
    b.reset_random(8).unwrap();
    assert_ne!(a.scene_obs(), b.scene_obs());
    for seed in 0..20 {
        a.reset_random(seed).unwrap();
        let snap = a.snapshot();
        for blk in &snap.blocks {
            assert!(
                !blk.contacts
                    .iter()
                    .any(|c| matches!(c.body, BodyRef::Block(_))),
                "seed {seed}: {:?}",
                blk.contacts
            );
        }
    }
}

fn rollout(seed: u64) -> Vec<u64> {
    let mut w = world();
    w.reset_random(seed).unwrap();
    let mut hashes = Vec::new();
    for i in 0..40 {
        let t = i as f32 * 0.3;
        w.step(&Action::CartesianRel([
            t.sin(),
            t.cos(),
            -0.5,
            0.1,
            0.0,
            -0.2,
            if i < 20 { 1.0 } else { -1.0 },
        ]));
        hashes.push(w.state_hash());
    }
    hashes
}

#[test]
fn rollouts_are_bit_identical_in_one_process_and_across_threads() {
    let a = rollout(3);
    assert_eq!(a, rollout(3));
    let handles: Vec<_> = (0..3).map(|_| std::thread::spawn(|| rollout(3))).collect();
    for h in handles {
        assert_eq!(a, h.join().unwrap());
    }
    assert_ne!(a, rollout(4));
}

/// The same rollout's final hash, checked against a second process (the test binary itself).
#[test]
fn rollouts_are_bit_identical_across_processes() {
    if std::env::var("PLAYTABLE_CHILD").is_ok() {
        println!("HASH={}", rollout(5).last().unwrap());
        return;
    }
    let exe = std::env::current_exe().unwrap();
    let out = std::process::Command::new(exe)
        .args([
            "--exact",
            "rollouts_are_bit_identical_across_processes",
            "--nocapture",
        ])
        .env("PLAYTABLE_CHILD", "1")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let child: u64 = text
        .lines()
        .find_map(|l| l.strip_prefix("HASH="))
        .unwrap_or_else(|| panic!("child printed no hash: {text}"))
        .trim()
        .parse()
        .unwrap();
    assert_eq!(child, *rollout(5).last().unwrap());
}

#[test]
fn bad_reset_vectors_are_rejected() {
    let mut w = world();
    let e = w
        .reset_from_obs(&EVAL_ROBOT_OBS[..14], &FIRST_EVAL_SCENE_OBS)
        .unwrap_err();
    assert!(
        e.to_string()
            .contains("robot_obs: expected 15 numbers, got 14"),
        "{e}"
    );
    let mut s = FIRST_EVAL_SCENE_OBS;
    s[7] = f32::NAN;
    let e = w.reset_from_obs(&EVAL_ROBOT_OBS, &s).unwrap_err();
    assert!(
        e.to_string()
            .contains("scene_obs: element 7 is not a finite number"),
        "{e}"
    );
}

#[test]
fn every_bundled_scene_builds() {
    for name in Scene::bundled_names() {
        let mut w =
            World::new(&Scene::load(name).unwrap()).unwrap_or_else(|e| panic!("scene {name}: {e}"));
        w.step(&Action::hold());
        assert_eq!(w.scene_obs().len(), 24);
    }
}

#[test]
fn visual_variation_is_seeded_keeps_hues_and_leaves_the_physics_alone() {
    use playtable_sim::{Action, Scene, World};
    let mut plain = Scene::load("D").unwrap();
    // Only the visual kinds here; sizes and distractors have their own test.
    let v = plain
        .variation
        .as_mut()
        .expect("scene D declares a [variation]");
    v.block_scale = None;
    v.distractors = None;
    let json = |s: &Scene| serde_json::to_string(s).unwrap();
    let (a, b, c) = (plain.varied(7), plain.varied(7), plain.varied(8));
    assert_eq!(json(&a), json(&b), "the same seed gives the same scene");
    assert_ne!(json(&a), json(&c), "different seeds differ");
    assert_ne!(json(&a), json(&plain));
    for (v, p) in a.blocks.iter().zip(&plain.blocks) {
        // A red block stays red: zero channels stay zero, the others scale together.
        for k in 0..3 {
            assert_eq!(v.color[k] == 0.0, p.color[k] == 0.0, "{}", v.name);
        }
        assert!(v.color.iter().all(|c| (0.0..=1.0).contains(c)));
    }
    let s = &a.cameras["static"];
    let d = |x: [f32; 3], y: [f32; 3]| (0..3).map(|k| (x[k] - y[k]).abs()).fold(0.0, f32::max);
    assert!(d(s.eye.unwrap(), plain.cameras["static"].eye.unwrap()) <= 0.01 + 1e-6);
    let (l, pl) = (&a.lighting, &plain.lighting);
    assert!((0.35..=0.55).contains(&l.ambient));
    let dot: f32 = (0..3).map(|k| l.toward_light[k] * pl.toward_light[k]).sum();
    let n = |v: [f32; 3]| v.iter().map(|x| x * x).sum::<f32>().sqrt();
    let angle = (dot / (n(l.toward_light) * n(pl.toward_light)))
        .clamp(-1.0, 1.0)
        .acos();
    assert!(angle.to_degrees() <= 25.0 + 1e-3, "{}", angle.to_degrees());
    // Only what the cameras see changes: the same actions give bit-identical states.
    let run = |scene: &Scene| {
        let mut w = World::new(scene).unwrap();
        w.reset_random(3).unwrap();
        for i in 0..20 {
            w.step(&Action::CartesianRel([
                0.4,
                -0.2,
                -0.3,
                0.0,
                0.0,
                0.1,
                if i < 10 { 1.0 } else { -1.0 },
            ]));
        }
        w.state_hash()
    };
    assert_eq!(run(&plain), run(&a));
}

#[test]
fn size_and_distractor_variation_is_seeded_and_physical() {
    use playtable_sim::chains::{reset_vectors, SymState};
    use playtable_sim::contacts::bodies;
    let plain = Scene::load("swapped").unwrap();
    let v = plain.variation.clone().unwrap();
    let dv = v.distractors.clone().unwrap();
    let json = |s: &Scene| serde_json::to_string(s).unwrap();
    assert_eq!(json(&plain.varied(5)), json(&plain.varied(5)));
    let mut added = 0;
    let mut scales = Vec::new();
    for seed in 0..12 {
        let s = plain.varied(seed);
        for (b, p) in s.blocks.iter().zip(&plain.blocks) {
            let f = b.scale / p.scale;
            assert!((0.9..=1.1).contains(&f), "seed {seed}: {f}");
            scales.push(f);
        }
        let extra = &s.distractors[plain.distractors.len()..];
        assert!(extra.len() <= dv.count[1]);
        added += extra.len();
        let e = s.eval.as_ref().unwrap();
        let mut taken = vec![e.table[0], e.table[1], e.slider_left, e.slider_right];
        taken.extend(plain.distractors.iter().map(|d| d.position));
        for d in extra {
            for k in 0..3 {
                assert!(dv.region.min[k] <= d.position[k] && d.position[k] <= dv.region.max[k]);
            }
            for q in &taken {
                let gap = (d.position[0] - q[0]).hypot(d.position[1] - q[1]);
                assert!(gap >= dv.clearance, "seed {seed}: {gap}");
            }
            taken.push(d.position);
        }
    }
    assert!(added > 0, "twelve seeds added no distractor");
    assert!(scales.windows(2).any(|w| w[0] != w[1]), "sizes do not vary");

    // A varied world: scaled boxes, distractors in the tree, blocks reset onto their surfaces
    // at rest, distractors back where the scene says, and the usual 24 scene_obs numbers.
    let seed = (0..12)
        .find(|s| plain.varied(*s).distractors.len() > plain.distractors.len())
        .unwrap();
    let scene = plain.varied(seed);
    let mut w = World::new(&scene).unwrap();
    let unscaled = World::new(&plain).unwrap();
    for i in 0..3 {
        let f = scene.blocks[i].scale / plain.blocks[i].scale;
        let (a, b) = (w.block_half_extents(i), unscaled.block_half_extents(i));
        for k in 0..3 {
            assert!((a[k] - b[k] * f).abs() < 1e-6);
        }
    }
    let names: Vec<String> = w.body_poses().into_iter().map(|(n, _)| n).collect();
    assert!(names.contains(&"distractor/yellow".to_string()));
    assert!(names.contains(&"distractor/varied0".to_string()));
    let state: SymState = serde_json::from_str(
        r#"{"led":0,"lightbulb":0,"slider":"right","drawer":"closed","red_block":"table","blue_block":"table","pink_block":"slider_left","grasped":0}"#,
    )
    .unwrap();
    let (robot, scene_obs) = reset_vectors(&w, &state).unwrap();
    assert_eq!(scene_obs.len(), 24);
    w.reset_from_obs(&robot, &scene_obs).unwrap();
    let before = w.body_poses();
    for _ in 0..30 {
        w.step(&Action::hold());
    }
    let snap = w.snapshot();
    for (i, b) in snap.blocks.iter().enumerate() {
        let on = bodies(&b.contacts);
        assert_eq!(on.len(), 1, "block {i} touches {:?}", b.contacts);
        assert!(b.linvel.iter().all(|v| v.abs() < 1e-3), "block {i} moves");
        let dz = b.position[2] - scene_obs[8 + 6 * i];
        assert!(
            dz.abs() < 2e-3,
            "block {i} settled {dz} m from its reset height"
        );
    }
    let after = w.body_poses();
    for ((name, p), (_, q)) in before.iter().zip(&after) {
        if name.starts_with("distractor/") {
            let moved = (p.translation - q.translation).length();
            assert!(moved < 2e-3, "{name} moved {moved} m at rest");
        }
    }
    // Knock the first distractor away; a reset puts it back.
    let body = w
        .phys
        .bodies
        .iter()
        .find(|(_, b)| {
            (b.position().translation
                - after
                    .iter()
                    .find(|(n, _)| n == "distractor/yellow")
                    .unwrap()
                    .1
                    .translation)
                .length()
                < 1e-6
        })
        .map(|(h, _)| h)
        .unwrap();
    w.phys.bodies[body].set_translation(rapier3d::math::Vector::new(0.0, -0.5, 1.0), true);
    w.reset_from_obs(&robot, &scene_obs).unwrap();
    let back = w
        .body_poses()
        .into_iter()
        .find(|(n, _)| n == "distractor/yellow")
        .unwrap()
        .1;
    let p = scene.distractors[0].position;
    assert!((back.translation.x - p[0]).abs() < 1e-3 && (back.translation.y - p[1]).abs() < 1e-3);
    // Bit-identical on rerun.
    let run = |s: &Scene| {
        let mut w = World::new(s).unwrap();
        w.reset_from_obs(&robot, &scene_obs).unwrap();
        for _ in 0..10 {
            w.step(&Action::CartesianRel([0.5, 0.3, -0.5, 0.0, 0.0, 0.0, -1.0]));
        }
        w.state_hash()
    };
    assert_eq!(run(&scene), run(&scene));
    assert_ne!(
        run(&scene),
        run(&plain),
        "sizes and distractors change the physics"
    );
}

#[test]
fn visuals_say_which_move_the_robot_always_blocks_only_while_they_move() {
    let mut w = world();
    w.reset_from_obs(&EVAL_ROBOT_OBS, &FIRST_EVAL_SCENE_OBS)
        .unwrap();
    for _ in 0..30 {
        w.step(&Action::CartesianRel([0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]));
    }
    let v = w.visuals();
    let moving = v.iter().filter(|p| p.moving).count();
    let fixed = v.iter().filter(|p| p.fixed).count();
    assert!(v.iter().all(|p| !(p.fixed && p.moving)));
    assert!(fixed > 0, "the floor, the desk's body, the robot's base");
    // The arm moves; the blocks and the desk's parts lie still: only robot links move.
    assert!(moving >= 8, "{moving} moving visuals");
    let mut dropped = w.scene_obs();
    dropped[8] += 0.05; // the first block 5 cm up
    w.reset_from_obs(&EVAL_ROBOT_OBS, &dropped).unwrap();
    w.step(&Action::hold());
    w.step(&Action::hold());
    let falling = w.visuals().iter().filter(|p| p.moving).count();
    assert!(
        falling > moving,
        "a falling block moves: {falling} moving visuals, {moving} before"
    );
}
