//! Scenes and assets compiled into the binary, so an installed `playtable` needs no checkout.

/// Bundled asset files (URDF), by file name.
pub const ASSETS: &[(&str, &str)] = &[
    (
        "panda_longer_finger.urdf",
        include_str!("../../assets/panda_longer_finger.urdf"),
    ),
    (
        "calvin_table_A.urdf",
        include_str!("../../assets/calvin_table_A.urdf"),
    ),
    (
        "calvin_table_B.urdf",
        include_str!("../../assets/calvin_table_B.urdf"),
    ),
    (
        "calvin_table_C.urdf",
        include_str!("../../assets/calvin_table_C.urdf"),
    ),
    (
        "calvin_table_D.urdf",
        include_str!("../../assets/calvin_table_D.urdf"),
    ),
    (
        "table_swapped.urdf",
        include_str!("../../assets/table_swapped.urdf"),
    ),
    (
        "block_small.urdf",
        include_str!("../../assets/block_small.urdf"),
    ),
    (
        "block_middle.urdf",
        include_str!("../../assets/block_middle.urdf"),
    ),
    (
        "block_big.urdf",
        include_str!("../../assets/block_big.urdf"),
    ),
];

/// Bundled scene files: (short name, file name, contents).
pub const SCENES: &[(&str, &str, &str)] = &[
    (
        "A",
        "calvin_A.toml",
        include_str!("../../scenes/calvin_A.toml"),
    ),
    (
        "B",
        "calvin_B.toml",
        include_str!("../../scenes/calvin_B.toml"),
    ),
    (
        "C",
        "calvin_C.toml",
        include_str!("../../scenes/calvin_C.toml"),
    ),
    (
        "D",
        "calvin_D.toml",
        include_str!("../../scenes/calvin_D.toml"),
    ),
    (
        "swapped",
        "swapped.toml",
        include_str!("../../scenes/swapped.toml"),
    ),
];

/// The contents of a bundled asset.
pub fn asset(name: &str) -> Option<&'static str> {
    ASSETS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// A bundled scene by short name (`D`) or file name (`calvin_D.toml`).
pub fn scene(name: &str) -> Option<(&'static str, &'static str)> {
    SCENES
        .iter()
        .find(|(short, file, _)| short.eq_ignore_ascii_case(name) || *file == name)
        .map(|(_, file, text)| (*file, *text))
}
