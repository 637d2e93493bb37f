//! Scene validation that reports every problem it finds, each with file, line, column and the
//! field path: syntax, unknown / missing / mistyped fields section by section, values that make
//! no sense, assets and URDFs, joint and link names, and the layout's geometry.

mod layout;
mod values;

use std::fmt;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::scene::{
    BlockConfig, CameraConfig, DeskConfig, DistractorConfig, EvalConfig, LightingConfig,
    PhysicsConfig, RobotConfig, Scene, SceneSource, SurfaceConfig, VariationConfig,
};

/// One problem of a scene.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Problem {
    /// The file it is in (the scene, or a URDF it names).
    pub path: PathBuf,
    /// Line, from 1, where known.
    pub line: Option<usize>,
    /// Column, from 1, where known.
    pub column: Option<usize>,
    /// Dotted field path (`robot.control.ik_lower`, `blocks[1].mass`); empty for syntax.
    pub field: String,
    /// What is wrong and what was expected.
    pub message: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.path.display())?;
        if let (Some(l), Some(c)) = (self.line, self.column) {
            write!(f, ":{l}:{c}")?;
        }
        if self.field.is_empty() {
            write!(f, ": {}", self.message)
        } else {
            write!(f, ": field `{}`: {}", self.field, self.message)
        }
    }
}

/// Finds where fields are in the scene text.
struct Locator {
    doc: Option<toml_edit::ImDocument<String>>,
    line_starts: Vec<usize>,
}

impl Locator {
    fn new(text: &str) -> Locator {
        let mut line_starts = vec![0];
        line_starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        Locator {
            doc: toml_edit::ImDocument::parse(text.to_string()).ok(),
            line_starts,
        }
    }

    fn line_col(&self, offset: usize) -> (usize, usize) {
        let line = self.line_starts.partition_point(|&s| s <= offset);
        let start = self.line_starts[line.saturating_sub(1)];
        (line, offset - start + 1)
    }

    /// The dotted path of the deepest field whose key or value holds byte `offset`.
    fn field_at(&self, offset: usize) -> Option<String> {
        fn walk(table: &toml_edit::Table, offset: usize, prefix: &str) -> Option<String> {
            for (key, item) in table.iter() {
                let path = if prefix.is_empty() {
                    key.to_string()
                } else {
                    format!("{prefix}.{key}")
                };
                let (k, v) = table.get_key_value(key)?;
                let within =
                    |r: Option<std::ops::Range<usize>>| r.is_some_and(|r| r.contains(&offset));
                match v {
                    toml_edit::Item::Table(t) => {
                        if let Some(p) = walk(t, offset, &path) {
                            return Some(p);
                        }
                        if within(k.span()) {
                            return Some(path);
                        }
                    }
                    toml_edit::Item::ArrayOfTables(a) => {
                        for (i, t) in a.iter().enumerate() {
                            let p = format!("{path}[{i}]");
                            if let Some(found) = walk(t, offset, &p) {
                                return Some(found);
                            }
                            if within(t.span()) {
                                return Some(p);
                            }
                        }
                    }
                    _ => {
                        if within(k.span()) || within(item.span()) {
                            return Some(path);
                        }
                    }
                }
            }
            None
        }
        walk(self.doc.as_ref()?.as_table(), offset, "")
    }

    /// The span of the deepest part of `field` that exists in the text (`a.b[2].c`).
    fn find(&self, field: &str) -> Option<(usize, usize)> {
        let doc = self.doc.as_ref()?;
        let mut table: &toml_edit::Table = doc.as_table();
        let mut best: Option<std::ops::Range<usize>> = None;
        for part in field.split('.').filter(|p| !p.is_empty()) {
            let (name, index) = match part.split_once('[') {
                Some((n, rest)) => (n, rest.trim_end_matches(']').parse::<usize>().ok()),
                None => (part, None),
            };
            let Some((key, item)) = table.get_key_value(name) else {
                break;
            };
            best = key.span().or_else(|| item.span()).or(best);
            let next: Option<&toml_edit::Table> = match (item, index) {
                (toml_edit::Item::ArrayOfTables(a), Some(i)) => {
                    let t = a.get(i);
                    if let Some(s) = t.and_then(|t| t.span()) {
                        best = Some(s);
                    }
                    t
                }
                (toml_edit::Item::Table(t), None) => Some(t),
                (toml_edit::Item::Value(toml_edit::Value::InlineTable(_)), _) => None,
                _ => None,
            };
            match next {
                Some(t) => table = t,
                None => break,
            }
        }
        best.map(|s| self.line_col(s.start))
    }
}

/// Collects problems, locating scene fields.
struct Problems<'a> {
    path: &'a Path,
    locator: Locator,
    list: Vec<Problem>,
}

impl Problems<'_> {
    fn add(&mut self, field: &str, message: impl Into<String>) {
        let at = self.locator.find(field);
        self.list.push(Problem {
            path: self.path.to_path_buf(),
            line: at.map(|a| a.0),
            column: at.map(|a| a.1),
            field: field.to_string(),
            message: message.into(),
        });
    }
}

fn field_from_text<T: DeserializeOwned>(
    text: &str,
    name: &str,
) -> Result<Option<T>, toml::de::Error> {
    struct Seed<'n, T>(&'n str, std::marker::PhantomData<T>);
    impl<'de, T: DeserializeOwned> serde::de::DeserializeSeed<'de> for Seed<'_, T> {
        type Value = Option<T>;
        fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<Option<T>, D::Error> {
            d.deserialize_map(self)
        }
    }
    impl<'de, T: DeserializeOwned> serde::de::Visitor<'de> for Seed<'_, T> {
        type Value = Option<T>;
        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str("a scene table")
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(
            self,
            mut map: A,
        ) -> Result<Option<T>, A::Error> {
            let mut found = None;
            while let Some(key) = map.next_key::<String>()? {
                if key == self.0 {
                    found = Some(map.next_value::<T>()?);
                } else {
                    map.next_value::<serde::de::IgnoredAny>()?;
                }
            }
            Ok(found)
        }
    }
    use serde::de::DeserializeSeed;
    Seed(name, std::marker::PhantomData).deserialize(toml::Deserializer::new(text))
}

fn section<T: DeserializeOwned>(
    p: &mut Problems<'_>,
    text: &str,
    name: &str,
    required: bool,
) -> Option<T> {
    match field_from_text::<T>(text, name) {
        Ok(Some(t)) => Some(t),
        Ok(None) => {
            if required {
                p.add(name, format!("missing field `{name}`"));
            }
            None
        }
        Err(e) => {
            let at = e.span().map(|s| s.start);
            let field = at
                .and_then(|o| p.locator.field_at(o))
                .unwrap_or_else(|| name.to_string());
            let pos = at.map(|o| p.locator.line_col(o));
            p.list.push(Problem {
                path: p.path.to_path_buf(),
                line: pos.map(|a| a.0),
                column: pos.map(|a| a.1),
                field,
                message: e.message().trim_end().to_string(),
            });
            None
        }
    }
}

const TOP_LEVEL: [&str; 12] = [
    "name",
    "description",
    "physics",
    "robot",
    "desk",
    "blocks",
    "distractors",
    "surfaces",
    "cameras",
    "eval",
    "lighting",
    "variation",
];

/// How far `check_text` goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Depth {
    /// Syntax and values only.
    Values,
    /// Also the assets, their URDFs and the joint and link names the scene uses: everything
    /// a scene needs to load, without building a world.
    Assets,
    /// Also builds the world and checks the layout's geometry (`playtable validate`).
    Geometry,
}

/// Parses and checks scene text to `depth`; the scene when it is usable, and every problem
/// found.
pub fn check_text(
    text: &str,
    source: SceneSource,
    bundled_name: &str,
    depth: Depth,
) -> (Option<Scene>, Vec<Problem>) {
    let path = source.display_path(bundled_name);
    let mut p = Problems {
        path: &path,
        locator: Locator::new(text),
        list: Vec::new(),
    };
    let table: toml::Table = match text.parse() {
        Ok(t) => t,
        Err(e) => {
            let e: toml::de::Error = e;
            let at = e.span().map(|s| p.locator.line_col(s.start));
            p.list.push(Problem {
                path: path.clone(),
                line: at.map(|a| a.0),
                column: at.map(|a| a.1),
                field: String::new(),
                message: format!("not valid TOML: {}", e.message().trim_end()),
            });
            return (None, p.list);
        }
    };
    for key in table.keys() {
        if !TOP_LEVEL.contains(&key.as_str()) {
            p.add(
                key,
                format!(
                    "unknown field `{key}`, expected one of {}",
                    TOP_LEVEL.map(|k| format!("`{k}`")).join(", ")
                ),
            );
        }
    }
    let name: Option<String> = section(&mut p, text, "name", true);
    let description: Option<String> = section(&mut p, text, "description", false);
    let physics: Option<PhysicsConfig> = section(&mut p, text, "physics", false);
    let robot: Option<RobotConfig> = section(&mut p, text, "robot", true);
    let desk: Option<DeskConfig> = section(&mut p, text, "desk", true);
    let surfaces: Option<std::collections::BTreeMap<String, SurfaceConfig>> =
        section(&mut p, text, "surfaces", true);
    let cameras: Option<std::collections::BTreeMap<String, CameraConfig>> =
        section(&mut p, text, "cameras", false);
    let eval: Option<EvalConfig> = section(&mut p, text, "eval", false);
    let lighting: Option<LightingConfig> = section(&mut p, text, "lighting", false);
    let variation: Option<VariationConfig> = section(&mut p, text, "variation", false);
    let blocks: Option<Vec<BlockConfig>> = section(&mut p, text, "blocks", true);
    let distractors: Option<Vec<DistractorConfig>> = section(&mut p, text, "distractors", false);
    let blocks_ok = blocks.is_some();
    let blocks = blocks.unwrap_or_default();
    let (Some(name), Some(robot), Some(desk), Some(surfaces), true) =
        (name, robot, desk, surfaces, blocks_ok)
    else {
        return (None, p.list);
    };
    if !p.list.is_empty() {
        return (None, p.list);
    }
    let scene = Scene {
        name,
        description: description.unwrap_or_default(),
        physics: physics.unwrap_or_default(),
        robot,
        desk,
        blocks,
        distractors: distractors.unwrap_or_default(),
        surfaces,
        cameras: cameras.unwrap_or_default(),
        eval,
        lighting: lighting.unwrap_or_default(),
        variation,
        source,
    };
    for (field, message) in scene.value_problems() {
        p.add(&field, message);
    }
    if !p.list.is_empty() || depth == Depth::Values {
        let ok = p.list.is_empty();
        return (ok.then_some(scene), p.list);
    }
    deep_checks(&scene, depth, &mut p);
    let ok = p.list.is_empty();
    (ok.then_some(scene), p.list)
}

/// Assets, URDFs and names, then (at `Depth::Geometry`) the geometry, which needs the world
/// built.
fn deep_checks(scene: &Scene, depth: Depth, p: &mut Problems<'_>) {
    let mut assets = vec![
        ("robot.urdf".to_string(), scene.robot.urdf.clone()),
        ("desk.urdf".to_string(), scene.desk.urdf.clone()),
    ];
    for (i, b) in scene.blocks.iter().enumerate() {
        assets.push((format!("blocks[{i}].urdf"), b.urdf.clone()));
    }
    for (i, d) in scene.distractors.iter().enumerate() {
        assets.push((format!("distractors[{i}].urdf"), d.urdf.clone()));
    }
    let varied = scene
        .variation
        .as_ref()
        .and_then(|v| v.distractors.as_ref());
    for (i, u) in varied
        .map(|d| d.urdf.as_slice())
        .unwrap_or_default()
        .iter()
        .enumerate()
    {
        assets.push((format!("variation.distractors.urdf[{i}]"), u.clone()));
    }
    let mut assets_ok = true;
    let mut parsed = Vec::new();
    for (field, name) in &assets {
        match scene.read_asset(name) {
            Err(_) => {
                assets_ok = false;
                p.add(
                    field,
                    format!("asset `{name}` not found next to the scene, in ../assets, or among the bundled assets"),
                );
            }
            Ok((path, text)) => match crate::urdf::parse(&path, &text) {
                Ok(robot) => parsed.push(robot),
                Err(e) => {
                    assets_ok = false;
                    p.list.push(Problem {
                        path: path.clone(),
                        line: None,
                        column: None,
                        field: String::new(),
                        message: format!(
                            "(named by `{field}`) {}",
                            strip_path(&e.to_string(), &path)
                        ),
                    });
                }
            },
        }
    }
    if !assets_ok {
        return;
    }
    names_exist(scene, &parsed[0], &parsed[1], p);
    if !p.list.is_empty() || depth != Depth::Geometry {
        return;
    }
    let world = match crate::World::new_unchecked(scene) {
        Ok(w) => w,
        Err(e) => {
            let text = e.to_string();
            let field = match &e {
                crate::SimError::SceneValue { field, .. } => field.clone(),
                _ => String::new(),
            };
            let message = match &e {
                crate::SimError::SceneValue { message, .. } => message.clone(),
                _ => text,
            };
            p.add(&field, message);
            return;
        }
    };
    for (field, message) in world.layout_problems() {
        p.add(&field, message);
    }
}

/// Every joint and link the scene names exists in the URDF it names.
fn names_exist(
    scene: &Scene,
    robot: &rapier3d_urdf::urdf_rs::Robot,
    desk: &rapier3d_urdf::urdf_rs::Robot,
    p: &mut Problems<'_>,
) {
    let joints = |r: &rapier3d_urdf::urdf_rs::Robot| -> Vec<String> {
        r.joints.iter().map(|j| j.name.clone()).collect()
    };
    let links = |r: &rapier3d_urdf::urdf_rs::Robot| -> Vec<String> {
        r.links.iter().map(|l| l.name.clone()).collect()
    };
    let c = &scene.robot.control;
    let mut want: Vec<(String, &str, &str, Vec<String>)> = Vec::new();
    let (rj, rl, dj, dl) = (joints(robot), links(robot), joints(desk), links(desk));
    for (i, j) in c.arm_joints.iter().enumerate() {
        want.push((
            format!("robot.control.arm_joints[{i}]"),
            j,
            "joint",
            rj.clone(),
        ));
    }
    for (i, j) in c.finger_joints.iter().enumerate() {
        want.push((
            format!("robot.control.finger_joints[{i}]"),
            j,
            "joint",
            rj.clone(),
        ));
    }
    want.push((
        "robot.control.hand_link".into(),
        &c.hand_link,
        "link",
        rl.clone(),
    ));
    want.push((
        "robot.control.tcp_link".into(),
        &c.tcp_link,
        "link",
        rl.clone(),
    ));
    for (name, cam) in &scene.cameras {
        if let Some(l) = &cam.link {
            want.push((format!("cameras.{name}.link"), l, "link", rl.clone()));
        }
    }
    let parts = &scene.desk.parts;
    for (f, j) in [
        ("door_joint", &parts.door_joint),
        ("drawer_joint", &parts.drawer_joint),
        ("button_joint", &parts.button_joint),
        ("switch_joint", &parts.switch_joint),
    ] {
        want.push((format!("desk.parts.{f}"), j, "joint", dj.clone()));
    }
    let lights = &scene.desk.lights;
    want.push((
        "desk.lights.led_link".into(),
        &lights.led_link,
        "link",
        dl.clone(),
    ));
    want.push((
        "desk.lights.bulb_link".into(),
        &lights.bulb_link,
        "link",
        dl.clone(),
    ));
    for (field, name, kind, known) in want {
        if !known.iter().any(|k| k == name) {
            let owner = if field.starts_with("desk") {
                &scene.desk.urdf
            } else {
                &scene.robot.urdf
            };
            p.add(
                &field,
                format!(
                    "no {kind} named `{name}` in {owner} (it has: {})",
                    known.join(", ")
                ),
            );
        }
    }
}

fn strip_path(message: &str, path: &Path) -> String {
    let prefix = format!("{}: ", path.display());
    message.strip_prefix(&prefix).unwrap_or(message).to_string()
}

/// Validates a scene file (or bundled scene name) deeply: every problem found.
pub fn check(spec: &str) -> Vec<Problem> {
    let path = Path::new(spec);
    if path.extension().is_some_and(|e| e == "toml") || path.exists() {
        return match crate::input::read_text(path, crate::input::limits::SCENE, "scene file") {
            Ok(text) => {
                check_text(
                    &text,
                    SceneSource::File(path.to_path_buf()),
                    "",
                    Depth::Geometry,
                )
                .1
            }
            Err(e) => vec![Problem {
                path: path.to_path_buf(),
                line: None,
                column: None,
                field: String::new(),
                message: strip_path(&e.to_string(), path),
            }],
        };
    }
    match crate::bundled::scene(spec) {
        Some((file, text)) => check_text(text, SceneSource::Bundled, file, Depth::Geometry).1,
        None => vec![Problem {
            path: path.to_path_buf(),
            line: None,
            column: None,
            field: String::new(),
            message: format!(
                "unknown scene: expected a path to a .toml file or one of the bundled scenes {}",
                Scene::bundled_names().join(", ")
            ),
        }],
    }
}
