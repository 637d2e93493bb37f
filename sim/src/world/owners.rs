//! Which (body, link) owns each collider: the table a contact snapshot looks every touched
//! collider up in.

use rapier3d::prelude::ColliderHandle;

use crate::contacts::ContactRef;

/// Collider -> owner, indexed by the collider's arena slot. A snapshot looks up every collider
/// its bodies' contact pairs name (about 70 lookups a snapshot); with a `HashMap` and std's
/// SipHash those lookups were a quarter of a snapshot's instructions. Nothing iterates it,
/// so the order of slots is never seen.
#[derive(Debug, Clone, Default)]
pub(crate) struct Owners {
    /// Per arena slot: the generation of the handle stored there, and its owner.
    slots: Vec<Option<(u32, ContactRef)>>,
}

impl Owners {
    /// Records `owner` as the owner of `collider` (replacing any owner it had).
    pub(crate) fn insert(&mut self, collider: ColliderHandle, owner: ContactRef) {
        let (index, generation) = collider.into_raw_parts();
        let index = index as usize;
        if self.slots.len() <= index {
            self.slots.resize(index + 1, None);
        }
        self.slots[index] = Some((generation, owner));
    }

    /// The owner of `collider`, if it has one (a collider of a removed body's slot, reused by
    /// another, has a new generation and so no owner here).
    pub(crate) fn get(&self, collider: &ColliderHandle) -> Option<&ContactRef> {
        let (index, generation) = collider.into_raw_parts();
        match self.slots.get(index as usize)? {
            Some((g, owner)) if *g == generation => Some(owner),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contacts::BodyRef;

    fn owner(body: BodyRef) -> ContactRef {
        ContactRef {
            body,
            link: "base_link".into(),
        }
    }

    #[test]
    fn an_owner_is_found_by_its_handle_only() {
        let mut owners = Owners::default();
        let a = ColliderHandle::from_raw_parts(3, 0);
        owners.insert(a, owner(BodyRef::Floor));
        assert_eq!(owners.get(&a), Some(&owner(BodyRef::Floor)));
        // The same slot at another generation, an empty slot, a slot past the end.
        assert_eq!(owners.get(&ColliderHandle::from_raw_parts(3, 1)), None);
        assert_eq!(owners.get(&ColliderHandle::from_raw_parts(1, 0)), None);
        assert_eq!(owners.get(&ColliderHandle::from_raw_parts(40, 0)), None);
        owners.insert(a, owner(BodyRef::Block(2)));
        assert_eq!(owners.get(&a), Some(&owner(BodyRef::Block(2))));
    }
}
