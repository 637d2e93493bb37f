//! Which (body, link) owns each collider, and each collider's box: the table a contact
//! snapshot searches.

use rapier3d::math::Pose;
use rapier3d::parry::bounding_volume::Aabb;
use rapier3d::prelude::{ColliderHandle, ColliderSet};

use crate::contacts::ContactRef;

/// Every collider a contact snapshot can name: its owner, looked up by the collider's arena
/// slot (a snapshot looks owners up often; with a `HashMap` and std's SipHash the lookups were
/// a quarter of a snapshot's instructions), and its shape's box in the collider's own frame,
/// so that a snapshot can find what is near a collider where everything is now.
#[derive(Debug, Clone, Default)]
pub(crate) struct Owners {
    /// Per arena slot: the owned collider there.
    slots: Vec<Option<Slot>>,
}

#[derive(Debug, Clone)]
struct Slot {
    /// The generation of the handle stored in the slot.
    generation: u32,
    owner: ContactRef,
    /// The collider's shape's box in the collider's frame.
    local_box: Aabb,
    /// Its pose when it was added and its box there: the desk's fixed links and the floor
    /// (most of the world's colliders) never move, and comparing a pose costs less than
    /// carrying a box by it.
    first: (Pose, Aabb),
}

impl Slot {
    /// The collider's box at `pose`.
    fn placed(&self, pose: &Pose) -> Aabb {
        match self.first {
            (first, aabb) if first == *pose => aabb,
            _ => self.local_box.transform_by(pose),
        }
    }
}

/// An owned collider with its box where it is now.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Placed<'a> {
    pub handle: ColliderHandle,
    pub owner: &'a ContactRef,
    /// Its local box carried by its pose: it contains the shape.
    pub aabb: Aabb,
}

impl Owners {
    /// Records `owner` as the owner of `collider`, one of `colliders` (it is left out when it
    /// is not there). Each collider is added once, when the world is built.
    pub(crate) fn insert(
        &mut self,
        collider: ColliderHandle,
        owner: ContactRef,
        colliders: &ColliderSet,
    ) {
        let Some(c) = colliders.get(collider) else {
            return;
        };
        let (index, generation) = collider.into_raw_parts();
        let index = index as usize;
        if self.slots.len() <= index {
            self.slots.resize(index + 1, None);
        }
        debug_assert!(
            self.slots[index].is_none(),
            "a collider's owner is set once"
        );
        let local_box = c.shape().compute_local_aabb();
        let pose = *c.position();
        self.slots[index] = Some(Slot {
            generation,
            owner,
            local_box,
            first: (pose, local_box.transform_by(&pose)),
        });
    }

    fn slot(&self, collider: &ColliderHandle) -> Option<&Slot> {
        let (index, generation) = collider.into_raw_parts();
        self.slots
            .get(index as usize)?
            .as_ref()
            .filter(|s| s.generation == generation)
    }

    /// The owner of `collider`, if it has one (a collider of a removed body's slot, reused by
    /// another, has a new generation and so no owner here).
    pub(crate) fn get(&self, collider: &ColliderHandle) -> Option<&ContactRef> {
        self.slot(collider).map(|s| &s.owner)
    }

    /// The box of owned `collider` where it is now.
    pub(crate) fn placed_box(
        &self,
        collider: &ColliderHandle,
        colliders: &ColliderSet,
    ) -> Option<Aabb> {
        Some(
            self.slot(collider)?
                .placed(colliders.get(*collider)?.position()),
        )
    }

    /// Every owned collider still in `colliders`, in slot order, with its box where it is now.
    pub(crate) fn placed(&self, colliders: &ColliderSet) -> Vec<Placed<'_>> {
        self.slots
            .iter()
            .enumerate()
            .filter_map(|(index, slot)| {
                let s = slot.as_ref()?;
                let handle = ColliderHandle::from_raw_parts(index as u32, s.generation);
                Some(Placed {
                    handle,
                    owner: &s.owner,
                    aabb: s.placed(colliders.get(handle)?.position()),
                })
            })
            .collect()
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
        use rapier3d::prelude::{ColliderBuilder, IslandManager, RigidBodySet, SoftBodySet};
        let mut colliders = ColliderSet::new();
        let a = colliders.insert(ColliderBuilder::ball(0.5).translation([1.0, 0.0, 0.0].into()));
        let b = colliders.insert(ColliderBuilder::cuboid(0.1, 0.2, 0.3));
        let mut owners = Owners::default();
        owners.insert(a, owner(BodyRef::Floor), &colliders);
        assert_eq!(owners.get(&a), Some(&owner(BodyRef::Floor)));
        // A collider without an owner, a slot past the end.
        assert_eq!(owners.get(&b), None);
        assert_eq!(owners.get(&ColliderHandle::from_raw_parts(40, 0)), None);
        // `a`'s slot reused by another collider: a new generation, no owner.
        colliders.remove(
            a,
            &mut IslandManager::new(),
            &mut RigidBodySet::new(),
            &mut SoftBodySet::new(),
            false,
        );
        let c = colliders.insert(ColliderBuilder::ball(0.1));
        assert_eq!(c.into_raw_parts().0, a.into_raw_parts().0);
        assert_eq!(owners.get(&c), None);
        // One box per owned collider still there, where it is.
        owners.insert(b, owner(BodyRef::Block(1)), &colliders);
        let placed = owners.placed(&colliders);
        assert_eq!(placed.len(), 1);
        assert_eq!(placed[0].handle, b);
        assert_eq!(placed[0].aabb.maxs.to_array(), [0.1, 0.2, 0.3]);
    }
}
