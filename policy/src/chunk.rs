//! Turning a model's or a server's numbers into actions: the action type they are in, and how
//! much of a chunk of K actions is executed before the policy is asked again.

use playtable_sim::Action;

use crate::PolicyError;

/// The action types a model or server may output, as [`Action::from_parts`] names them.
pub const ACTION_TYPES: &[&str] = &["cartesian_rel", "cartesian_abs", "joint_rel", "joint_abs"];

/// How numbers become actions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChunkSpec {
    /// One of [`ACTION_TYPES`].
    pub action_type: &'static str,
    /// Actions of each chunk executed (`None`: all of it).
    pub execute: Option<usize>,
}

impl ChunkSpec {
    /// The action type named `name`, or what was expected.
    pub fn action_type(name: &str) -> Result<&'static str, String> {
        ACTION_TYPES
            .iter()
            .copied()
            .find(|k| *k == name)
            .ok_or_else(|| {
                format!(
                    "action type `{name}`: expected one of {}",
                    ACTION_TYPES.join(", ")
                )
            })
    }

    /// The numbers per action the type takes.
    pub fn lengths(&self) -> &'static [usize] {
        match self.action_type {
            "cartesian_rel" => &[7],
            "cartesian_abs" => &[7, 8],
            _ => &[8],
        }
    }

    /// The lengths as words: `7`, `7 or 8`.
    pub fn lengths_text(&self) -> String {
        let l: Vec<String> = self.lengths().iter().map(|n| n.to_string()).collect();
        l.join(" or ")
    }

    /// The actions of a chunk of `values.len() / len` actions of `len` numbers each, the
    /// first `execute` of them; `what` names the numbers in errors (`output \`action\``).
    pub fn actions(
        &self,
        values: &[f64],
        len: usize,
        what: &str,
    ) -> Result<Vec<Action>, PolicyError> {
        let k = values.len() / len.max(1);
        let take = self.execute.map_or(k, |n| n.min(k));
        let mut chunk = Vec::with_capacity(take);
        for (i, a) in values.chunks_exact(len).take(take).enumerate() {
            if let Some(j) = a.iter().position(|x| !x.is_finite()) {
                return Err(PolicyError(format!(
                    "{what} is {} at action {i}, element {j} (no action to execute)",
                    a[j]
                )));
            }
            let action = Action::from_parts(self.action_type, a)
                .map_err(|e| PolicyError(format!("{what}, action {i}: {e}")))?;
            chunk.push(action);
        }
        if chunk.is_empty() {
            return Err(PolicyError(format!("{what} holds no action")));
        }
        Ok(chunk)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_are_cut_and_checked() {
        let rel = ChunkSpec {
            action_type: "cartesian_rel",
            execute: Some(2),
        };
        let values: Vec<f64> = (0..21).map(|i| f64::from(i) * 0.01).collect();
        let c = rel.actions(&values, 7, "x").unwrap();
        assert_eq!(c.len(), 2);
        assert!(matches!(c[1], Action::CartesianRel(a) if (a[0] - 0.07).abs() < 1e-7));
        let mut bad = values.clone();
        bad[9] = f64::NAN;
        let e = rel.actions(&bad, 7, "output `action`").unwrap_err().0;
        assert_eq!(
            e,
            "output `action` is NaN at action 1, element 2 (no action to execute)"
        );
        let all = ChunkSpec {
            execute: None,
            ..rel
        };
        assert_eq!(all.actions(&values, 7, "x").unwrap().len(), 3);
        assert!(all
            .actions(&[], 7, "reply")
            .unwrap_err()
            .0
            .contains("holds no action"));
        assert!(ChunkSpec::action_type("fly")
            .unwrap_err()
            .contains("expected one of"));
        let joint = ChunkSpec {
            action_type: ChunkSpec::action_type("joint_abs").unwrap(),
            execute: None,
        };
        assert_eq!(joint.lengths_text(), "8");
    }
}
