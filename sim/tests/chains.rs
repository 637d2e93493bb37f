//! Chain generation (spec 6.1) and reset vectors (spec 6.5).

// The positions keep the spec's digits as published.
#![allow(clippy::excessive_precision)]

use std::collections::{BTreeMap, BTreeSet};

use playtable_sim::chains::{self, Drawer, Place, Slider, SymState};
use playtable_sim::{Scene, TaskTable, World};

#[test]
fn there_are_192_initial_states() {
    let s = SymState::initial_states();
    assert_eq!(s.len(), 192);
    let distinct: BTreeSet<String> = s.iter().map(|x| x.to_string()).collect();
    assert_eq!(distinct.len(), 192);
}

#[test]
fn the_default_list_is_valid_seeded_and_covers_every_task() {
    let table = TaskTable::bundled();
    let a = chains::generate(table, 1000, 0);
    assert_eq!(a.len(), 1000);
    assert_eq!(a, chains::generate(table, 1000, 0), "same seed, same list");
    assert_ne!(
        a,
        chains::generate(table, 1000, 1),
        "another seed, another list"
    );
    let states: BTreeSet<String> = a.iter().map(|c| c.state.to_string()).collect();
    assert_eq!(states.len(), 192);
    let mut count: BTreeMap<&str, usize> = BTreeMap::new();
    for c in &a {
        let tasks: Vec<_> = c.tasks.iter().map(|t| table.get(t).unwrap()).collect();
        assert!(
            chains::valid_chain(table, &c.state, &tasks),
            "invalid chain {c:?}"
        );
        for t in &c.tasks {
            *count.entry(t).or_default() += 1;
        }
    }
    assert_eq!(count.len(), 34, "tasks seen: {count:?}");
    let unique: BTreeSet<String> = a
        .iter()
        .map(|c| format!("{} {:?}", c.state, c.tasks))
        .collect();
    assert_eq!(unique.len(), 1000, "no duplicate chains");
    // A short list is the head of the default one.
    assert_eq!(chains::generate(table, 50, 0), a[..50].to_vec());
}

/// The generated lists are pinned: every evaluation, golden result and published number is
/// made on them, so a faster generator must draw exactly the same chains. Seed 0 is CALVIN's
/// own list: written in CALVIN's format it is its `eval_sequences.json` byte for byte (the md5
/// of the file CALVIN's `get_sequences(1000)` writes with `json.dump(..., indent=4)`, as
/// RoboFlamingo and others publish it).
#[test]
fn the_generated_lists_are_pinned_and_seed_0_is_calvins() {
    use md5::{Digest, Md5};
    let table = TaskTable::bundled();
    let calvin = chains::to_calvin_json(&chains::generate(table, 1000, 0));
    let md5: String = Md5::digest(calvin.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(md5, "dd9695b40bec35035451a1e3610bca51");
    let list = chains::generate(table, 1000, 7);
    let hash = playtable_sim::hash::Fnv1a::default()
        .part(serde_json::to_string(&list).unwrap().as_bytes())
        .hex();
    assert_eq!(hash, "c0fe947bf95d90ba");
    // CALVIN's format reads back as the same list.
    assert_eq!(
        chains::parse_sequences(&calvin, table).unwrap(),
        chains::generate(table, 1000, 0)
    );
}

#[test]
fn preconditions_and_effects() {
    let table = TaskTable::bundled();
    let s = SymState {
        led: 0,
        lightbulb: 1,
        slider: Slider::Right,
        drawer: Drawer::Closed,
        red_block: Place::Table,
        blue_block: Place::SliderLeft,
        pink_block: Place::SliderRight,
        grasped: 0,
    };
    let t = |n: &str| table.get(n).unwrap();
    assert_eq!(
        s.branches(t("lift_blue_block_slider")).len(),
        1,
        "door right exposes the left compartment"
    );
    assert!(
        s.branches(t("lift_pink_block_slider")).is_empty(),
        "the right compartment is covered"
    );
    assert!(s.branches(t("turn_on_lightbulb")).is_empty());
    assert_eq!(s.branches(t("turn_off_lightbulb"))[0].lightbulb, 0);
    assert!(
        s.branches(t("push_into_drawer")).is_empty(),
        "drawer closed"
    );
    let lifted = s.branches(t("lift_red_block_table"))[0];
    assert_eq!((lifted.red_block, lifted.grasped), (Place::Grasped, 1));
    assert!(
        lifted.branches(t("turn_on_led")).is_empty(),
        "lights need a free gripper"
    );
    for part in ["open_drawer", "move_slider_left"] {
        assert!(
            lifted.branches(t(part)).is_empty(),
            "{part} needs a free gripper (CALVIN's \"grasped\": 0)"
        );
    }
    // CALVIN's place names the compartment on the door's side (the door right: `slider_right`),
    // though a lift from the shelf with the door right takes the left one.
    let placed = lifted.branches(t("place_in_slider"))[0];
    assert_eq!((placed.red_block, placed.grasped), (Place::SliderRight, 0));
    assert!(placed.branches(t("lift_red_block_slider")).is_empty());
    // Chains need distinct categories: open then close the drawer is not a chain.
    let bad: Vec<_> = [
        "open_drawer",
        "close_drawer",
        "turn_on_led",
        "rotate_red_block_left",
        "move_slider_left",
    ]
    .iter()
    .map(|n| t(n))
    .collect();
    assert!(!chains::valid_chain(table, &s, &bad));
}

#[test]
fn reset_vectors_follow_the_state() {
    let world = World::new(&Scene::load("D").unwrap()).unwrap();
    let s = SymState {
        led: 1,
        lightbulb: 1,
        slider: Slider::Left,
        drawer: Drawer::Open,
        red_block: Place::SliderLeft,
        blue_block: Place::Table,
        pink_block: Place::SliderRight,
        grasped: 0,
    };
    let (r, o) = chains::reset_vectors(&world, &s).unwrap();
    assert!((r[7] + 1.21779124).abs() < 1e-6 && r[14] == 1.0);
    assert!(
        (o[0] - 0.28).abs() < 1e-6 && (o[1] - 0.22).abs() < 1e-6 && (o[3] - 0.088).abs() < 1e-6
    );
    assert_eq!((o[4], o[5]), (1.0, 1.0));
    assert!(
        (o[6] + 0.240851662).abs() < 1e-6,
        "red in slider_left: {:?}",
        &o[6..9]
    );
    assert!((o[18] - 0.070341633).abs() < 1e-6, "pink in slider_right");
    assert!(
        (o[12] - 0.05).abs() < 1e-6 || (o[12] - 0.229995412).abs() < 1e-6,
        "blue on a table slot: {:?}",
        &o[12..15]
    );
    for k in [11, 17, 23] {
        assert!(o[k] >= 1.1780 && o[k] <= 1.9636, "yaw {}", o[k]);
    }
    assert_eq!(
        chains::reset_vectors(&world, &s).unwrap().1,
        o,
        "seeded by the state"
    );
}

/// CALVIN's own start states (spec 6.5): the slot order and yaws drawn from numpy's legacy
/// generator seeded by pyhash's fnv1_32 of the state. The first state is the spec's worked
/// example (the first of CALVIN's published list, seed 2138410836); the other two were worked
/// out with numpy 2.x's `np.random.seed` / `shuffle` / `uniform` and an FNV-1 written apart
/// from playtable's (seeds 2378831930 and 1917324198; their slots stay in order).
#[test]
fn reset_vectors_are_calvins_own() {
    let world = World::new(&Scene::load("D").unwrap()).unwrap();
    let state = |led, bulb, slider, drawer, red, blue, pink| SymState {
        led,
        lightbulb: bulb,
        slider,
        drawer,
        red_block: red,
        blue_block: blue,
        pink_block: pink,
        grasped: 0,
    };
    let (t0, t1) = (
        [0.0500000896f32, -0.120000177, 0.459990009],
        [0.229995412f32, -0.11999514, 0.45999001],
    );
    let left = [-0.240851662f32, 0.0924044687, 0.460990009];
    let right = [0.070341633f32, 0.0924044687, 0.460990009];
    let cases = [
        (
            state(
                1,
                1,
                Slider::Left,
                Drawer::Open,
                Place::SliderLeft,
                Place::Table,
                Place::SliderRight,
            ),
            [0.28, 0.22, 0.088, 1.0, 1.0],
            [left, t1, right],
            [1.8859410064104645f64, 1.488143437705632, 1.4683986863194542],
        ),
        (
            state(
                0,
                0,
                Slider::Right,
                Drawer::Closed,
                Place::Table,
                Place::SliderRight,
                Place::Table,
            ),
            [0.0, 0.0, 0.0, 0.0, 0.0],
            [t0, right, t1],
            [1.8323200670768354, 1.7972442272317013, 1.7366229651781522],
        ),
        (
            state(
                0,
                1,
                Slider::Right,
                Drawer::Open,
                Place::Table,
                Place::Table,
                Place::SliderLeft,
            ),
            [0.0, 0.22, 0.088, 1.0, 0.0],
            [t0, t1, left],
            [1.935583244092335, 1.5695029472573117, 1.4646328121735683],
        ),
    ];
    for (s, parts, places, yaws) in cases {
        let (_, o) = chains::reset_vectors(&world, &s).unwrap();
        let got_parts = [o[0], o[1], o[3], o[4], o[5]];
        for (g, w) in got_parts.iter().zip(parts) {
            assert!(
                (g - w).abs() < 1e-6,
                "{s}: parts {got_parts:?}, CALVIN {parts:?}"
            );
        }
        for i in 0..3 {
            let p = &o[6 + 6 * i..9 + 6 * i];
            for (g, w) in p.iter().zip(places[i]) {
                assert!(
                    (g - w).abs() < 1e-6,
                    "{s}: block {i} at {p:?}, CALVIN {:?}",
                    places[i]
                );
            }
            assert_eq!(o[11 + 6 * i], yaws[i] as f32, "{s}: block {i}'s yaw");
            assert_eq!((o[9 + 6 * i], o[10 + 6 * i]), (0.0, 0.0));
        }
    }
}

#[test]
fn reads_calvins_published_format() {
    let table = TaskTable::bundled();
    let text = r#"[[{"led": 1, "lightbulb": 1, "slider": "left", "drawer": "open", "red_block": "slider_left",
        "blue_block": "table", "pink_block": "slider_right", "grasped": 0}, ["rotate_blue_block_right",
        "move_slider_right", "lift_red_block_slider", "place_in_slider", "turn_off_lightbulb"]]]"#;
    let c = chains::parse_sequences(text, table).unwrap();
    assert_eq!(c.len(), 1);
    assert_eq!(c[0].tasks[2], "lift_red_block_slider");
    assert_eq!(c[0].state.slider, Slider::Left);
    let e = chains::parse_sequences(r#"[[{"led": 1, "lightbulb": 1, "slider": "left", "drawer": "open", "red_block": "slider_left",
        "blue_block": "table", "pink_block": "slider_right", "grasped": 0}, ["fly"]]]"#, table).unwrap_err();
    assert!(e.contains("chain 0: unknown task `fly`"), "{e}");
    assert!(chains::parse_sequences("{}", table).is_err());
}
