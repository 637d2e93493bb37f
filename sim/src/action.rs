//! CALVIN's four action forms (spec 2.4-2.5) and their JSON encoding.

use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError};

/// The largest magnitude of any number of an action read from a file or from Python.
pub const ACTION_LIMIT: f64 = 1000.0;

/// Gripper command: any value > 0 opens, anything else closes (CALVIN's eval binarization).
pub fn gripper_opens(value: f32) -> bool {
    value > 0.0
}

/// Target orientation of an absolute Cartesian action.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Orientation {
    /// CALVIN Euler angles (rx, ry, rz).
    Euler([f32; 3]),
    /// Quaternion (x, y, z, w).
    Quaternion([f32; 4]),
}

/// One control-step command.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Action {
    /// (dx, dy, dz, drx, dry, drz, gripper), normalized: position × max_rel_pos, orientation ×
    /// max_rel_orn, added to the persistent target pose. Not clipped (as in CALVIN).
    CartesianRel([f32; 7]),
    /// Absolute TCP target: position, orientation, gripper.
    CartesianAbs {
        /// World position (m).
        position: [f32; 3],
        /// Orientation.
        orientation: Orientation,
        /// Gripper command.
        gripper: f32,
    },
    /// 7 joint deltas added to the measured joint angles, plus the gripper.
    JointRel([f32; 8]),
    /// 7 absolute joint targets, plus the gripper.
    JointAbs([f32; 8]),
}

impl Action {
    /// A zero relative action with the gripper open.
    pub fn hold() -> Action {
        Action::CartesianRel([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    }

    /// The action's type name and numbers, as [`Action::from_parts`] takes them back (and
    /// action files spell them: `{"type": ..., "action": [...]}`).
    pub fn to_parts(&self) -> (&'static str, Vec<f32>) {
        match self {
            Action::CartesianRel(v) => ("cartesian_rel", v.to_vec()),
            Action::CartesianAbs {
                position,
                orientation,
                gripper,
            } => {
                let mut v = position.to_vec();
                match orientation {
                    Orientation::Euler(e) => v.extend_from_slice(e),
                    Orientation::Quaternion(q) => v.extend_from_slice(q),
                }
                v.push(*gripper);
                ("cartesian_abs", v)
            }
            Action::JointRel(v) => ("joint_rel", v.to_vec()),
            Action::JointAbs(v) => ("joint_abs", v.to_vec()),
        }
    }

    /// Builds an action from its type name and numbers, checking length, finiteness and
    /// magnitude: every number within ±[`ACTION_LIMIT`], checked before the conversion to the
    /// simulator's `f32` (where 1e308 would become infinity and wedge the target pose).
    pub fn from_parts(kind: &str, v: &[f64]) -> Result<Action> {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(SimError::InvalidAction(format!(
                "element {i} is not a finite number ({})",
                v[i]
            )));
        }
        if let Some(i) = v.iter().position(|x| x.abs() > ACTION_LIMIT) {
            return Err(SimError::InvalidAction(format!(
                "element {i} is {}: action numbers must lie within ±{ACTION_LIMIT} (normalized \
                 relative actions are clipped to ±1; positions are metres, angles radians)",
                if v[i].abs() >= 1e6 {
                    format!("{:e}", v[i])
                } else {
                    v[i].to_string()
                }
            )));
        }
        let f: Vec<f32> = v.iter().map(|x| *x as f32).collect();
        let need = |n: &[usize]| -> Result<()> {
            if n.contains(&f.len()) {
                Ok(())
            } else {
                let want = n
                    .iter()
                    .map(|x| x.to_string())
                    .collect::<Vec<_>>()
                    .join(" or ");
                Err(SimError::InvalidAction(format!(
                    "`{kind}` expects {want} numbers, got {}",
                    f.len()
                )))
            }
        };
        match kind {
            "cartesian_rel" => {
                need(&[7])?;
                Ok(Action::CartesianRel(f.try_into().unwrap_or_default()))
            }
            "cartesian_abs" => {
                need(&[7, 8])?;
                let position = [f[0], f[1], f[2]];
                let (orientation, gripper) = if f.len() == 7 {
                    (Orientation::Euler([f[3], f[4], f[5]]), f[6])
                } else {
                    let q = [f[3], f[4], f[5], f[6]];
                    let n = q.iter().map(|x| x * x).sum::<f32>().sqrt();
                    if n < 1e-6 {
                        return Err(SimError::InvalidAction("quaternion has zero length".into()));
                    }
                    (Orientation::Quaternion(q), f[7])
                };
                Ok(Action::CartesianAbs { position, orientation, gripper })
            }
            "joint_rel" => {
                need(&[8])?;
                Ok(Action::JointRel(f.try_into().unwrap_or_default()))
            }
            "joint_abs" => {
                need(&[8])?;
                Ok(Action::JointAbs(f.try_into().unwrap_or_default()))
            }
            other => Err(SimError::InvalidAction(format!(
                "unknown action type `{other}`: expected cartesian_rel, cartesian_abs, joint_rel or joint_abs"
            ))),
        }
    }

    /// Parses one JSON action (an action-file line).
    pub fn from_json(text: &str) -> Result<Action> {
        use serde_json::Value;
        const FORMS: &str =
            "expected a JSON array of 7 numbers or {\"type\": ..., \"action\": [...]}";
        let bad = |m: String| SimError::InvalidAction(m);
        let value: Value = serde_json::from_str(text).map_err(|e| {
            // The line is the file's (the caller names it); serde's "line 1" is not.
            let full = e.to_string();
            let at = format!(" at line {} column {}", e.line(), e.column());
            let message = full.strip_suffix(&at).unwrap_or(&full);
            bad(format!(
                "{FORMS}: not valid JSON ({message} at column {})",
                e.column()
            ))
        })?;
        let numbers = |v: &[Value], what: &str| -> Result<Vec<f64>> {
            v.iter()
                .enumerate()
                .map(|(i, x)| {
                    x.as_f64().ok_or_else(|| {
                        bad(format!(
                            "{what} element {i} is {}: expected a number",
                            shown(x)
                        ))
                    })
                })
                .collect()
        };
        match value {
            Value::Array(v) => Action::from_parts("cartesian_rel", &numbers(&v, "the array's")?),
            Value::Object(map) => {
                if let Some(k) = map.keys().find(|k| *k != "type" && *k != "action") {
                    return Err(bad(format!(
                        "unknown key `{k}`: expected only \"type\" and \"action\""
                    )));
                }
                let kind = match map.get("type") {
                    Some(Value::String(k)) => k.as_str(),
                    Some(other) => {
                        return Err(bad(format!(
                            "\"type\" is {}: expected a string",
                            shown(other)
                        )))
                    }
                    None => return Err(bad(format!("{FORMS}: the object has no \"type\""))),
                };
                match map.get("action") {
                    Some(Value::Array(v)) => Action::from_parts(kind, &numbers(v, "\"action\"")?),
                    Some(other) => Err(bad(format!(
                        "\"action\" is {}: expected an array of numbers",
                        shown(other)
                    ))),
                    None => Err(bad(format!("{FORMS}: the object has no \"action\""))),
                }
            }
            other => Err(bad(format!("{FORMS}, got {}", shown(&other)))),
        }
    }

    /// The gripper command of this action.
    pub fn gripper(&self) -> f32 {
        match self {
            Action::CartesianRel(a) => a[6],
            Action::CartesianAbs { gripper, .. } => *gripper,
            Action::JointRel(a) | Action::JointAbs(a) => a[7],
        }
    }
}

/// A JSON value for a message, cut to a readable length.
fn shown(v: &serde_json::Value) -> String {
    let text = v.to_string();
    match text.char_indices().nth(40) {
        Some((at, _)) => format!("{}...", &text[..at]),
        None => text,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn parts_round_trip() {
        let all = [
            Action::CartesianRel([0.1, -0.2, 0.3, 0.0, 0.5, -1.0, 1.0]),
            Action::CartesianAbs {
                position: [0.1, 0.2, 0.3],
                orientation: Orientation::Euler([3.1, 0.0, 1.5]),
                gripper: -1.0,
            },
            Action::CartesianAbs {
                position: [0.1, 0.2, 0.3],
                orientation: Orientation::Quaternion([0.0, 0.0, 0.0, 1.0]),
                gripper: 1.0,
            },
            Action::JointRel([0.01; 8]),
            Action::JointAbs([0.5; 8]),
        ];
        for a in all {
            let (kind, v) = a.to_parts();
            let wide: Vec<f64> = v.iter().map(|x| f64::from(*x)).collect();
            assert_eq!(Action::from_parts(kind, &wide).unwrap(), a);
        }
    }

    use super::*;

    #[test]
    fn parses_every_form() {
        assert!(matches!(
            Action::from_json("[1,0,0,0,0,0,1]").unwrap(),
            Action::CartesianRel(_)
        ));
        let a =
            Action::from_json(r#"{"type":"cartesian_abs","action":[0.1,-0.2,0.5,3.14,0,1.57,-1]}"#)
                .unwrap();
        assert!(matches!(
            a,
            Action::CartesianAbs {
                orientation: Orientation::Euler(_),
                ..
            }
        ));
        let a = Action::from_json(r#"{"type":"cartesian_abs","action":[0.1,-0.2,0.5,0,0,0,1,-1]}"#)
            .unwrap();
        assert!(matches!(
            a,
            Action::CartesianAbs {
                orientation: Orientation::Quaternion(_),
                ..
            }
        ));
        assert!(matches!(
            Action::from_json(r#"{"type":"joint_rel","action":[0,0,0,0,0,0,0,1]}"#).unwrap(),
            Action::JointRel(_)
        ));
        assert!(matches!(
            Action::from_json(r#"{"type":"joint_abs","action":[0,0,0,0,0,0,0,1]}"#).unwrap(),
            Action::JointAbs(_)
        ));
    }

    #[test]
    fn rejects_bad_actions() {
        for (text, needle) in [
            ("[1,0,0]", "expects 7 numbers, got 3"),
            (
                r#"{"type":"fly","action":[1]}"#,
                "unknown action type `fly`",
            ),
            (
                r#"{"type":"cartesian_abs","action":[0,0,0,0,0,0,0,1]}"#,
                "zero length",
            ),
            ("nonsense", "expected a JSON array"),
            (
                r#"{"type":"joint_abs","action":[0,0,0]}"#,
                "expects 8 numbers",
            ),
            // Finite in f64, infinite in f32: refused before the conversion.
            (
                "[1e308,0,0,0,0,0,1]",
                "element 0 is 1e308: action numbers must lie within",
            ),
            (
                r#"{"type":"cartesian_abs","action":[0.5,0,1001,0,0,0,1]}"#,
                "element 2 is 1001",
            ),
        ] {
            let e = Action::from_json(text).unwrap_err().to_string();
            assert!(e.contains(needle), "{text}: {e}");
        }
        let e = Action::from_parts("cartesian_rel", &[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0, 1.0])
            .unwrap_err();
        assert!(
            e.to_string().contains("element 1 is not a finite number"),
            "{e}"
        );
        let e = Action::from_parts("joint_abs", &[f64::INFINITY; 8]).unwrap_err();
        assert!(
            e.to_string().contains("element 0 is not a finite number"),
            "{e}"
        );
    }
}
