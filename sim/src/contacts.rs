//! Contact snapshots: which (body, link) pairs each block and the robot touch, with CALVIN's
//! about-1-mm threshold (spec 5.1, 8.2).

use std::collections::BTreeSet;
use std::fmt;

use serde::{Serialize, Serializer};

/// A body of the world, as the task checks tell them apart.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum BodyRef {
    /// The robot (any link).
    Robot,
    /// The desk (its links are told apart by name).
    Desk,
    /// A movable block, by scene index.
    Block(usize),
    /// The floor plane.
    Floor,
    /// A distractor object, by scene index: no task names it.
    Distractor(usize),
}

/// One touched (body, link) pair.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ContactRef {
    /// The body.
    pub body: BodyRef,
    /// The URDF link name (`base_link` for blocks and the floor).
    pub link: String,
}

impl fmt::Display for ContactRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.body {
            BodyRef::Robot => write!(f, "robot/{}", self.link),
            BodyRef::Desk => write!(f, "desk/{}", self.link),
            BodyRef::Block(i) => write!(f, "block{i}"),
            BodyRef::Distractor(i) => write!(f, "distractor{i}"),
            BodyRef::Floor => write!(f, "floor"),
        }
    }
}

impl Serialize for ContactRef {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// Contacts of one body, sorted.
pub type ContactSet = BTreeSet<ContactRef>;

/// Distinct bodies in a contact set.
pub fn bodies(set: &ContactSet) -> BTreeSet<&BodyRef> {
    set.iter().map(|c| &c.body).collect()
}
