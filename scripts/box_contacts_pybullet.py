#!/usr/bin/env python3
"""What pybullet (CALVIN's physics) reports between two boxes of CALVIN's block sizes near an
edge, beside the true distance: the README's "Physics choices" (contacts in snapshots) quotes
it. Run with the interpreter of scripts/calvin-setup.sh's virtualenv:

    "$(scripts/calvin-setup.sh | head -1)" scripts/box_contacts_pybullet.py

Prints one line per case: the true distance, `p.getClosestPoints`, and the contact points
`p.getContactPoints` has after one `p.stepSimulation()`.
"""

import math

import pybullet as p

# CALVIN's small block and the red one, x 0.8 (calvin-facts: the blocks' scale).
UPPER = (0.02, 0.02, 0.02)
LOWER = (0.028, 0.02, 0.02)


def box(half, pos, mass=1.0):
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half)
    return p.createMultiBody(baseMass=mass, baseCollisionShapeIndex=shape, basePosition=pos)


def report(name, truth, upper, lower):
    closest = [round(c[8] * 1000, 3) for c in p.getClosestPoints(upper, lower, 0.01)]
    p.stepSimulation()
    touching = [round(c[8] * 1000, 3) for c in p.getContactPoints(upper, lower)]
    print(f"{name}: true {truth * 1000:.3f} mm, closest {closest} mm, contacts {touching} mm")


def main():
    p.connect(p.DIRECT)
    p.setTimeStep(1 / 240)

    # Set down beside or over the lower box, never touching it before.
    p.setGravity(0, 0, 0)
    top = 2 * LOWER[2] + UPPER[2]
    for past, up in [(0.0002, 0.0005), (0.0005, 0.0005), (0.0008, 0.0005), (0.001, 0.0005)]:
        lower = box(LOWER, (0, 0, LOWER[2]), mass=0)
        upper = box(UPPER, (LOWER[0] + UPPER[0] + past, 0, top + up))
        report(f"{past * 1000:.1f} mm past the end, {up * 1000:.1f} mm up", math.hypot(past, up),
               upper, lower)
        p.removeBody(upper)
        p.removeBody(lower)
    for up in [0.0002, 0.0005, 0.001, 0.003]:
        lower = box(LOWER, (0, 0, LOWER[2]), mass=0)
        upper = box(UPPER, (0, 0, top + up))
        report(f"set {up * 1000:.1f} mm above its top", up, upper, lower)
        p.removeBody(upper)
        p.removeBody(lower)

    # Rested on it under gravity first, then lifted.
    p.setGravity(0, 0, -9.81)
    for up in [0.0002, 0.0005, 0.0008, 0.0012]:
        lower = box(LOWER, (0, 0, LOWER[2]), mass=0)
        upper = box(UPPER, (0, 0, top + 0.002))
        for _ in range(240):
            p.stepSimulation()
        pos, quat = p.getBasePositionAndOrientation(upper)
        p.resetBasePositionAndOrientation(upper, (pos[0], pos[1], pos[2] + up), quat)
        p.resetBaseVelocity(upper, [0, 0, 0], [0, 0, 0])
        report(f"rested on it, lifted {up * 1000:.1f} mm", up, upper, lower)
        p.removeBody(upper)
        p.removeBody(lower)


if __name__ == "__main__":
    main()
