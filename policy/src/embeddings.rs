//! Instruction embeddings read from a file: what an ONNX model with an
//! `instruction_embedding` input is fed, and what a dataset's language annotations carry.

use std::collections::HashMap;
use std::path::Path;

use playtable_sim::TaskTable;

use crate::LoadError;

/// One vector per instruction, all of one length.
#[derive(Debug, Clone)]
pub struct Embeddings {
    dim: usize,
    by_instruction: HashMap<String, Vec<f32>>,
}

impl Embeddings {
    /// Reads an embeddings file: a JSON object from task names (meaning the task's eval
    /// instruction) or instructions to vectors of one length. Also gives the file's text
    /// back, for hashing.
    pub fn read(path: &Path) -> Result<(Embeddings, String), LoadError> {
        let err = |message: String| LoadError::Embeddings {
            path: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|source| LoadError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let map: HashMap<String, Vec<f32>> = serde_json::from_str(&text).map_err(|e| {
            err(format!(
                "{e}: expected a JSON object from task names (or instructions) to arrays of numbers"
            ))
        })?;
        let table = TaskTable::bundled();
        let mut by_instruction = HashMap::new();
        let mut dim = None;
        let mut keys: Vec<&String> = map.keys().collect();
        keys.sort();
        for key in keys {
            let v = &map[key];
            match dim {
                None => dim = Some(v.len()),
                Some(d) if d != v.len() => {
                    return Err(err(format!(
                        "`{key}` has {} numbers, others have {d}",
                        v.len()
                    )))
                }
                Some(_) => {}
            }
            if v.is_empty() {
                return Err(err(format!("`{key}` is an empty vector")));
            }
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(err(format!("`{key}`: element {i} is not a finite number")));
            }
            let instruction = match table.get(key) {
                Some(task) => task.instruction.clone(),
                None => key.clone(),
            };
            by_instruction.insert(instruction, v.clone());
        }
        let dim = dim.ok_or_else(|| err("the file has no vectors".into()))?;
        Ok((
            Embeddings {
                dim,
                by_instruction,
            },
            text,
        ))
    }

    /// The vectors' length.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The vector of an instruction.
    pub fn get(&self, instruction: &str) -> Option<&[f32]> {
        self.by_instruction.get(instruction).map(Vec::as_slice)
    }
}
