#!/usr/bin/env python3
"""Writes playtable's URDF assets (robot, four desks, blocks) from the numbers below.

The committed .urdf files are this script's output; edit the numbers here and rerun
`python3 assets/tools/generate_urdf.py` from the repository root. Sources of every number:
../shared/spec/calvin-facts.md sections 1.2-1.6 and 2.1 (all lengths already scaled by 0.8).
"""
import math
import os

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")


def f(v):
    return " ".join(f"{x:.6g}" for x in v)


def box_inertia(m, sx, sy, sz):
    return (m * (sy * sy + sz * sz) / 12, m * (sx * sx + sz * sz) / 12, m * (sx * sx + sy * sy) / 12)


def inertial(m, xyz=(0, 0, 0), diag=None):
    if diag is None:
        diag = (m * 0.004, m * 0.004, m * 0.004)
    return (f'    <inertial><origin xyz="{f(xyz)}" rpy="0 0 0"/><mass value="{m:.6g}"/>'
            f'<inertia ixx="{diag[0]:.6g}" ixy="0" ixz="0" iyy="{diag[1]:.6g}" iyz="0" izz="{diag[2]:.6g}"/></inertial>\n')


def geom(kind, dims):
    if kind == "box":
        return f'<box size="{f(dims)}"/>'
    if kind == "cylinder":
        return f'<cylinder radius="{dims[0]:.6g}" length="{dims[1]:.6g}"/>'
    if kind == "sphere":
        return f'<sphere radius="{dims[0]:.6g}"/>'
    raise ValueError(kind)


def shapes(parts, material=None, collide=True, visual=True):
    """parts: list of (kind, dims, xyz, rpy)."""
    s = ""
    for kind, dims, xyz, rpy in parts:
        mat = f'<material name="{material}"/>' if material else ""
        if visual:
            s += (f'    <visual><origin xyz="{f(xyz)}" rpy="{f(rpy)}"/><geometry>{geom(kind, dims)}</geometry>{mat}</visual>\n')
        if collide:
            s += (f'    <collision><origin xyz="{f(xyz)}" rpy="{f(rpy)}"/><geometry>{geom(kind, dims)}</geometry></collision>\n')
    return s


def aabox(lo, hi):
    """A box part from its min and max corners."""
    c = [(a + b) / 2 for a, b in zip(lo, hi)]
    d = [b - a for a, b in zip(lo, hi)]
    return ("box", d, c, (0, 0, 0))


# The cabinet's 60 deg incline (housings, switch, sliding door): a point is x along the desk, s
# up the slope along SLOPE and n out of the slope along NORMAL (world frame, metres).
SLOPE = (0.0, 0.5, math.sqrt(3) / 2)
NORMAL = (0.0, -math.sqrt(3) / 2, 0.5)


def incline_box(x, s, n, origin=(0, 0, 0)):
    """A box part lying on the incline, from its (lo, hi) spans in x, s and n, placed in the
    frame of a link whose origin is `origin` (world)."""
    xc, sc, nc = [(a + b) / 2 for a, b in (x, s, n)]
    c = (xc, sc * SLOPE[1] + nc * NORMAL[1], sc * SLOPE[2] + nc * NORMAL[2])
    return ("box", (x[1] - x[0], s[1] - s[0], n[1] - n[0]), tuple(a - o for a, o in zip(c, origin)),
            (math.pi / 3, 0, 0))


def incline_slab(x, a, b, depth, inside, origin=(0, 0, 0), grow=0.0):
    """A box part on the incline whose outer face runs from a to b ((s, n) points of a
    cross-section's outline), `depth` thick toward the point `inside` (s, n), over the x
    span `x`: a bevelled edge made of boxes. `grow` moves the face outward."""
    (s0, n0), (s1, n1) = a, b
    length = math.hypot(s1 - s0, n1 - n0)
    ds, dn = (s1 - s0) / length, (n1 - n0) / length
    ns, nn = dn, -ds
    if (inside[0] - s0) * ns + (inside[1] - n0) * nn < 0:
        ns, nn = -ns, -nn
    s0, n0, s1, n1 = s0 - ns * grow, n0 - nn * grow, s1 - ns * grow, n1 - nn * grow
    sc = (s0 + s1) / 2 + ns * depth / 2
    nc = (n0 + n1) / 2 + nn * depth / 2
    c = ((x[0] + x[1]) / 2, sc * SLOPE[1] + nc * NORMAL[1], sc * SLOPE[2] + nc * NORMAL[2])
    # A roll of pi/3 lays a box's y and z axes along SLOPE and NORMAL; theta more turns its y
    # axis (the face's direction) toward NORMAL.
    theta = math.atan2(dn, ds)
    return ("box", (x[1] - x[0], length, depth), tuple(a - o for a, o in zip(c, origin)),
            (math.pi / 3 + theta, 0, 0))


def incline_coords(y, z):
    """(s, n) of a world point (y, z) on the incline's cross-section."""
    return (y * SLOPE[1] + z * SLOPE[2], y * NORMAL[1] + z * NORMAL[2])


def ring_boxes(centre, r_in, r_out, sides, z):
    """A regular polygonal ring (vertices at r_in and r_out, one at angle 0) as one box per
    side, from z[0] to z[1]."""
    (cx, cy), (z0, z1) = centre, z
    a_in, a_out = r_in * math.cos(math.pi / sides), r_out * math.cos(math.pi / sides)
    width = 2 * r_out * math.sin(math.pi / sides)
    boxes = []
    for k in range(sides):
        # The side between the vertices at 2 pi k / n and 2 pi (k + 1) / n faces outward here.
        a = 2 * math.pi * (k + 0.5) / sides
        r = (a_in + a_out) / 2
        boxes.append(("box", (a_out - a_in, width, z1 - z0), (cx + r * math.cos(a), cy + r * math.sin(a), (z0 + z1) / 2), (0, 0, a)))
    return boxes


def slab(sign, a, b, depth, width):
    """A box whose outer face runs from a to b ((z, y) points of a finger's outline on its +y
    side, mirrored to -y for sign -1), `depth` thick inward, `width` along x."""
    (z0, y0), (z1, y1) = a, b
    length = math.hypot(z1 - z0, y1 - y0)
    dz, dy = (z1 - z0) / length, (y1 - y0) / length
    # Inward normal (toward the closing plane) in (z, y): (dy, -dz) rotated to point to -y.
    nz, ny = dy, -dz
    if ny > 0:
        nz, ny = -nz, -ny
    cz = (z0 + z1) / 2 + nz * depth / 2
    cy = (y0 + y1) / 2 + ny * depth / 2
    # A roll about x by phi takes the box's z axis to (y, z) = (-sin phi, cos phi).
    phi = math.asin(-dy)
    return ("box", (width, depth, length), (0, sign * cy, cz), (sign * phi, 0, 0))


def link(name, body="", m=None, diag=None, com=(0, 0, 0)):
    s = f'  <link name="{name}">\n'
    if m is not None:
        s += inertial(m, com, diag)
    s += body + "  </link>\n"
    return s


def joint(name, kind, parent, child, xyz, rpy=(0, 0, 0), axis=None, limit=None):
    s = f'  <joint name="{name}" type="{kind}">\n    <parent link="{parent}"/><child link="{child}"/>\n'
    s += f'    <origin xyz="{f(xyz)}" rpy="{f(rpy)}"/>\n'
    if axis is not None:
        s += f'    <axis xyz="{f(axis)}"/>\n'
    if limit is not None:
        s += f'    <limit lower="{limit[0]:.6g}" upper="{limit[1]:.6g}" effort="{limit[2]:.6g}" velocity="{limit[3]:.6g}"/>\n'
    return s + "  </joint>\n"


# ---------------------------------------------------------------- robot (spec 2.1)
def panda():
    pi = math.pi
    masses = [2.7, 2.73, 2.04, 2.08, 3.0, 1.3, 0.2]
    origins = [((0, 0, 0.333), (0, 0, 0)), ((0, 0, 0), (-pi / 2, 0, 0)), ((0, -0.316, 0), (pi / 2, 0, 0)),
               ((0.0825, 0, 0), (pi / 2, 0, 0)), ((-0.0825, 0.384, 0), (-pi / 2, 0, 0)),
               ((0, 0, 0), (pi / 2, 0, 0)), ((0.088, 0, 0), (pi / 2, 0, 0))]
    lower = [-2.9671, -1.8326, -2.9671, -3.1416, -2.9671, -0.0873, -2.9671]
    upper = [2.9671, 1.8326, 2.9671, 0.0, 2.9671, 3.8223, 2.9671]
    effort = [87, 87, 87, 87, 12, 12, 12]
    velocity = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]
    # Link bodies: simple capsule-like cylinders that follow each link to the next joint (in the
    # link's own frame), sized like the real Panda shells.
    bodies = [
        [("cylinder", (0.06, 0.14), (0, 0, 0.07), (0, 0, 0))],                       # link0 (base)
        [("cylinder", (0.06, 0.2), (0, 0, -0.1), (0, 0, 0))],                         # link1
        [("cylinder", (0.06, 0.2), (0, -0.1, 0), (pi / 2, 0, 0))],                    # link2
        [("cylinder", (0.055, 0.18), (0, 0, -0.09), (0, 0, 0))],                      # link3
        [("cylinder", (0.055, 0.12), (-0.04, 0.04, 0), (pi / 2, 0, 0))],             # link4
        [("cylinder", (0.055, 0.22), (0, 0.03, -0.13), (0, 0, 0))],                   # link5
        [("cylinder", (0.042, 0.1), (0.04, 0, 0), (0, pi / 2, 0))],                   # link6
        [("cylinder", (0.038, 0.08), (0, 0, 0.06), (0, 0, 0))],                       # link7 (+flange)
    ]
    s = '<?xml version="1.0"?>\n<!-- Generated by assets/tools/generate_urdf.py: a Panda-like arm with CALVIN\'s longer fingers. -->\n'
    s += '<robot name="panda_longer_finger">\n'
    s += '  <material name="white"><color rgba="0.95 0.95 0.95 1"/></material>\n'
    s += '  <material name="dark"><color rgba="0.25 0.25 0.28 1"/></material>\n'
    s += link("panda_link0", shapes(bodies[0], "white"), 4.0)
    for i in range(7):
        s += link(f"panda_link{i + 1}", shapes(bodies[i + 1], "white"), masses[i])
    for i in range(7):
        s += joint(f"panda_joint{i + 1}", "revolute", f"panda_link{i}", f"panda_link{i + 1}", origins[i][0], origins[i][1],
                   (0, 0, 1), (lower[i], upper[i], effort[i], velocity[i]))
    s += link("panda_link8")
    s += joint("panda_joint8", "fixed", "panda_link7", "panda_link8", (0, 0, 0.107))
    # The hand narrows toward the fingers as the real one does (CALVIN's collision mesh: 20 cm
    # along y, 5 cm thick along x down to hand z 0.04, 3.8 cm below, where the fingers leave
    # it): one 5 cm box down to 0.055, 6 mm a side too thick at the bottom, caught the
    # switch's bar on the way back from a push and pulled it off again (fixture `switch`).
    # The mesh goes on to 0.066 around the finger roots; that last centimetre is left out, as
    # before: with it the hand's end met the housing beside the right compartment in lifts of
    # the long block lying across x there (0 of 3, it stops 1 mm short of the shift that
    # clears it). Above z 0.005 the arm's last link stands in for the mesh's wider top.
    hand = [("box", (0.05, 0.2, 0.035), (0, 0, 0.0225), (0, 0, 0)),
            ("box", (0.038, 0.2, 0.015), (0, 0, 0.0475), (0, 0, 0))]
    s += link("panda_hand", shapes(hand, "white"), 0.81, com=(0, 0, 0.03))
    s += joint("panda_hand_joint", "fixed", "panda_link8", "panda_hand", (0, 0, 0), (0, 0, -pi / 4))
    # Longer fingers: each a bar from the finger joint (hand z 0.0584) down past the TCP (hand z
    # 0.14) to a pad at 0.155. The inner face sits on the link origin plane so the opening width
    # equals the sum of the two joint values (robot_obs[6]).
    t = 0.012  # finger body thickness along the closing axis
    for k, sign in ((1, 1), (2, -1)):
        # The finger body, then the pad as a 2x2 grid of boxes. Separate colliders give rapier
        # separate friction anchors, which is what stops a pinched block from pivoting about
        # the closing axis (one manifold per finger has no torsional friction against a
        # multibody link).
        parts = [("box", (0.02, t, 0.046), (0, sign * t / 2, 0.023), (0, 0, 0))]
        for px in (-0.005, 0.005):
            for pz, pl in ((0.0577, 0.0245), (0.0834, 0.026)):
                parts.append(("box", (0.0095, PAD_T, pl), (px, sign * PAD_T / 2, pz), (0, 0, 0)))
        # The outer side follows CALVIN's finger (the convex hull pybullet collides with): 2.7 cm
        # from the closing plane at the root, 2.15 cm at z 0.034, 0.65 cm at z 0.0906, as two
        # slanted slabs. It is what meets the door's handle when the closed hand pushes it.
        for (z0, y0), (z1, y1), depth in FINGER_OUTLINE:
            parts.append(slab(sign, (z0, y0), (z1, y1), depth, 0.021))
        s += link(f"panda_leftfinger" if k == 1 else "panda_rightfinger", shapes(parts, "dark"), FINGER_MASS, com=(0, sign * t / 2, 0.05),
                  diag=box_inertia(FINGER_MASS, 0.02, t, 0.0966))
        s += joint(f"panda_finger_joint{k}", "prismatic", "panda_hand", "panda_leftfinger" if k == 1 else "panda_rightfinger",
                   (0, 0, 0.0584), (0, 0, 0), (0, sign, 0), (0.0, 0.04, 20, 0.2))
    s += link("tcp")
    s += joint("tcp_joint", "fixed", "panda_hand", "tcp", (0, 0, 0.14))
    cam = [("box", (0.08, 0.025, 0.01), (0, 0, 0), (0, 0, 0))]
    s += link("gripper_cam", shapes(cam, "white", collide=False), 0.2)
    s += joint("gripper_cam_joint", "fixed", "panda_hand", "gripper_cam", (-0.1, 0, 0), (1.3, 0, -1.57))
    s += "</robot>\n"
    return s


# ---------------------------------------------------------------- desks (spec 1.2-1.5)
SCENES = {
    #      button xy        switch x  door x  door range  drawer x  led x   bulb (x, y)      plank x span
    "A": dict(button=(-0.28, -0.12), switch=0.30, door=-0.10, door_max=0.28, drawer=0.10, led=-0.28, bulb=(0.30, 0.132), plank=(-0.364, 0.164)),
    "B": dict(button=(0.28, -0.12), switch=-0.32, door=0.088, door_max=0.304, drawer=0.18, led=0.28, bulb=(-0.32, 0.136), plank=(-0.184, 0.344)),
    "C": dict(button=(-0.12, -0.12), switch=-0.32, door=0.06, door_max=0.24, drawer=0.10, led=-0.12, bulb=(-0.32, 0.132), plank=(-0.184, 0.344)),
    "D": dict(button=(-0.12, -0.12), switch=0.30, door=-0.10, door_max=0.28, drawer=0.18, led=-0.12, bulb=(0.30, 0.132), plank=(-0.364, 0.164)),
}
# playtable's own example desk (scene `swapped`, not one of CALVIN's): the sliding door in the
# right half of the cabinet, the drawer centred, the switch and the button on the left.
EXTRA = {
    "swapped": dict(button=(-0.28, -0.12), switch=-0.32, door=0.088, door_max=0.304, drawer=0.0, led=-0.28, bulb=(-0.32, 0.136), plank=(-0.184, 0.344)),
}
X0, X1 = -0.44, 0.44          # desk width
YF, YB = -0.18, 0.18          # front and back faces
DRAWER_HALF_X = 0.225


# pybullet gives every mesh hull a collision margin of about 1 mm, outside the hull
# (measured: closest-point distances to the switch's and the fingers' hulls read 0.96-1.06 mm
# short of the geometry), so CALVIN's switch bar collides as if 1 mm larger all round. The
# bar's colliders carry that margin; its visual does not.
SWITCH_MARGIN = 0.001


def switch_parts(sx, origin, m):
    """CALVIN's switch at joint 0 (its collision hulls): a bar 12 cm wide across x, 3.2 cm
    along the slope (s 0.451-0.483), 2.3 cm thick (n 0.236-0.259), on two 2 cm posts at its
    ends standing on the housing, so a finger fits under the bar (3.3 cm of room) and a push
    on its front face from below slides it up; grown by `m` all round. The bar's top edges
    are rounded as the hulls are, the front one reaching furthest downhill-and-out (the side
    a closed hand coming in level meets) at s 0.4546, n 0.258: the top 5.6 mm is a narrower
    box and each edge two bevels through the hull's points. A square edge there met the hand
    2.7 mm sooner along y and led CALVIN's lever by 2-4 mm (fixture `switch`)."""
    _, n_face = incline_coords(0.02, 0.44)
    bar_x, mid = (sx - 0.06 - m, sx + 0.06 + m), (0.467, 0.245)
    bar_s = (0.451 - m, 0.483 + m)
    bevels = [((0.451, 0.2534), (0.4546, 0.258)), ((0.4546, 0.258), (0.4571, 0.259)),
              ((0.483, 0.2534), (0.4803, 0.2575)), ((0.4803, 0.2575), (0.4767, 0.259))]
    return ([incline_box(bar_x, bar_s, (0.236 - m, 0.2534), origin),
             incline_box(bar_x, (0.4571, 0.4767), (0.2534, 0.259 + m), origin)]
            + [incline_slab(bar_x, a, b, 0.005, mid, origin, m) for a, b in bevels]
            + [incline_box((x0 - m, x1 + m), bar_s, (n_face - 0.004, 0.236), origin)
               for x0, x1 in ((sx - 0.06, sx - 0.04), (sx + 0.04, sx + 0.06))])


def desk(name, p, robot_name):
    pi = math.pi
    dx = p["drawer"]
    cav = (dx - DRAWER_HALF_X - 0.005, dx + DRAWER_HALF_X + 0.005)   # drawer cavity x
    px0, px1 = p["plank"]
    parts = []
    # Lower body with the drawer cavity (z 0.31-0.40, open to the front).
    if cav[0] > X0:
        parts.append(aabox((X0, YF, 0), (cav[0], YB, 0.40)))
    if cav[1] < X1:
        parts.append(aabox((cav[1], YF, 0), (X1, YB, 0.40)))
    parts.append(aabox((max(cav[0], X0), YF, 0), (min(cav[1], X1), YB, 0.31)))
    parts.append(aabox((max(cav[0], X0), 0.075, 0.31), (min(cav[1], X1), YB, 0.40)))
    # Table top (front work area) and the floor of the rear cabinet.
    parts.append(aabox((X0, YF, 0.40), (X1, 0.02, 0.44)))
    parts.append(aabox((X0, 0.02, 0.40), (X1, YB, 0.42)))
    # Fill the cabinet floor up to 0.44 where the shelf (plank) is not.
    if px0 > X0:
        parts.append(aabox((X0, 0.02, 0.42), (px0, 0.16, 0.44)))
    if px1 < X1:
        parts.append(aabox((px1, 0.02, 0.42), (X1, 0.16, 0.44)))
    # Back wall, cabinet roof and the rear panel carrying the LED and the bulb.
    parts.append(aabox((X0, 0.16, 0.42), (X1, YB, 0.628)))
    # Roof and rear panel start at y 0.16 (spec 1.2 has the panel top from 0.14), leaving the
    # hand room over the shelf.
    parts.append(aabox((X0, 0.16, 0.61), (X1, YB, 0.628)))
    parts.append(aabox((X0, 0.16, 0.628), (X1, YB, 0.648)))
    # The slanted housings beside the shelf (CALVIN's base mesh): the cabinet floor there is a
    # 60 deg incline from the shelf's front edge (y 0.02, z 0.44) up to the roof's height
    # (0.628, reached at y 0.1285), flat behind. The switch slides on the one on its side.
    s_lo, n_face = incline_coords(0.02, 0.44)
    s_hi, _ = incline_coords(0.1285, 0.628)
    for hx0, hx1 in ((X0, px0), (px1, X1)):
        if hx1 - hx0 > 1e-6:
            parts.append(incline_box((hx0, hx1), (s_lo, s_hi), (n_face - 0.04, n_face)))
            # Solid under the slab (rays along the shelf find the housing's side face): steps
            # whose front top edges lie on the incline, 4 cm deep so the slab (8 cm thick
            # vertically) covers each step's top.
            for y0 in (0.02, 0.06, 0.10):
                parts.append(aabox((hx0, y0, 0.42), (hx1, 0.16, 0.44 + math.sqrt(3) * (y0 - 0.02))))
            parts.append(aabox((hx0, 0.1285, 0.42), (hx1, 0.16, 0.628)))
    # Button housing: CALVIN's is a ring 2 cm tall, a regular 12-gon with vertices at r 0.04
    # outside and 0.03 inside; the button (r 0.032) rests on it and presses down into the hole,
    # whose floor is the desk top. Fingers that follow the button go into the hole too (a
    # solid pad stopped them at 0.46 while CALVIN's pressed on to 0.0298). One box per side:
    # each spans the outer side, so neighbours meet at the outer vertices and overlap inside.
    bx, by = p["button"]
    parts += ring_boxes((bx, by), 0.03, 0.04, 12, (0.44, 0.46))
    sx = p["switch"]

    s = '<?xml version="1.0"?>\n<!-- Generated by assets/tools/generate_urdf.py: CALVIN-like desk, scene ' + name + '. -->\n'
    s += f'<robot name="{robot_name}">\n'
    s += '  <material name="wood"><color rgba="0.61 0.46 0.31 1"/></material>\n'
    s += '  <material name="front"><color rgba="0.63 0.52 0.41 1"/></material>\n'
    s += '  <material name="black"><color rgba="0.02 0.02 0.02 1"/></material>\n'
    s += '  <material name="gray"><color rgba="0.4 0.4 0.4 1"/></material>\n'
    s += '  <material name="handle"><color rgba="0.55 0.55 0.57 1"/></material>\n'
    s += '  <material name="lamp"><color rgba="1 1 1 1"/></material>\n'
    s += link("base_link", shapes(parts, "wood"))

    # Button: cylinder r 0.032, h 0.024, origin at its bottom centre, presses down 0.02.
    s += link("button_link", shapes([("cylinder", (0.032, 0.024), (0, 0, 0.012), (0, 0, 0))], "black"), 0.1538)
    s += link("button_top")
    s += joint("button_top_frame", "fixed", "button_link", "button_top", (0, 0, 0.024))
    s += joint("base__button", "prismatic", "base_link", "button_link", (bx, by, 0.46), (0, 0, 0), (0, 0, -1), (0, 0.02, 4, 1))

    # Switch: a handle on the housing's incline (`switch_parts`), sliding up the slope (world
    # direction SLOPE) by 0.088.
    sw_o = (sx, 0.0609, 0.4949)
    visual, collision = switch_parts(sx, sw_o, 0.0), switch_parts(sx, sw_o, SWITCH_MARGIN)
    s += link("switch_link", shapes(visual, "gray", collide=False) + shapes(collision, visual=False), 0.2388)
    # Frame-only links (no geometry) naming the points a hand grasps or presses: the middle of
    # the switch bar's front (downhill) face.
    front = incline_box((sx, sx), (0.451, 0.451), (0.2475, 0.2475), sw_o)[2]
    s += link("switch_handle")
    s += joint("switch_handle_frame", "fixed", "switch_link", "switch_handle", front)
    s += joint("base__switch", "prismatic", "base_link", "switch_link", sw_o, (0, 0, 0), SLOPE, (0, 0.088, 4, 1))

    # Sliding door: CALVIN's plate (its collision hulls at joint 0: 28.2 cm along x, s
    # 0.380-0.621 up the slope, n 0.202-0.225) with its handle: a bar 4.2 cm wide over s
    # 0.443-0.582, n 0.260-0.283, on posts at s 0.421-0.443 and 0.558-0.582, so fingers fit
    # between the bar and the plate. The joint origin sits at the door's left edge; positive
    # values move it to -x.
    do = (p["door"], 0.075, 0.535)
    dx0 = p["door"]
    hxs = (dx0 + 0.119, dx0 + 0.161)
    door = [incline_box((dx0 - 0.001, dx0 + 0.281), (0.380, 0.621), (0.202, 0.225), do),
            incline_box(hxs, (0.443, 0.582), (0.260, 0.283), do),
            incline_box(hxs, (0.421, 0.443), (0.225, 0.283), do),
            incline_box(hxs, (0.558, 0.582), (0.225, 0.260), do)]
    plate_c = door[0][2]
    handle_c = incline_box(hxs, (0.5125, 0.5125), (0.2715, 0.2715), do)[2]
    s += link("slide_link", shapes(door, "front"), 1.5435, com=plate_c)
    s += link("door_handle")
    s += joint("door_handle_frame", "fixed", "slide_link", "door_handle", handle_c)
    s += joint("base__slide", "prismatic", "base_link", "slide_link", do, (0, 0, 0), (-1, 0, 0),
               (0, p["door_max"], 4, 1))

    # Drawer: open box (outer 0.44 x 0.245 x 0.08, floor top at +0.021) with a handle 8 cm
    # in front. Positive values pull it toward the robot (-y).
    hx, y0, y1 = 0.22, -0.18, 0.065
    dr = [aabox((-hx, y0, 0), (hx, y1, 0.021)),
          aabox((-hx, y0, 0.021), (hx, y0 + 0.025, 0.08)),
          aabox((-hx, y1 - 0.025, 0.021), (hx, y1, 0.08)),
          aabox((-hx, y0 + 0.025, 0.021), (-hx + 0.043, y1 - 0.025, 0.08)),
          aabox((hx - 0.043, y0 + 0.025, 0.021), (hx, y1 - 0.025, 0.08)),
          # CALVIN's handle: a bar 19 cm wide (y -0.261 to -0.238, z 0.02-0.06 above the
          # joint) between two 2.5 cm posts back to the front panel, 24 cm overall.
          aabox((-0.096, -0.261, 0.02), (0.096, -0.238, 0.06)),
          aabox((-0.121, -0.261, 0.02), (-0.096, y0, 0.062)),
          aabox((0.096, -0.261, 0.02), (0.121, y0, 0.062))]
    s += link("drawer_link", shapes(dr, "front"), 4.2313, com=(0, -0.06, 0.03))
    s += link("drawer_handle")
    s += joint("drawer_handle_frame", "fixed", "drawer_link", "drawer_handle", (0, -0.25, 0.04))
    s += link("drawer_inside")
    s += joint("drawer_inside_frame", "fixed", "drawer_link", "drawer_inside", (0, -0.0575, 0.021))
    s += joint("base__drawer", "prismatic", "base_link", "drawer_link", (dx, 0, 0.32), (0, 0, 0), (0, -1, 0), (0, 0.22, 4, 1))

    # Lights (fixed links; their colour is switched by the button/switch logic).
    s += link("led_link", shapes([("box", (0.16, 0.04, 0.016), (0, 0, 0.008), (0, 0, 0))], "lamp"), 0.204)
    s += joint("base__led", "fixed", "base_link", "led_link", (p["led"], 0.17, 0.648))
    bu = [("cylinder", (0.018, 0.012), (0, 0, 0.006), (0, 0, 0)), ("sphere", (0.028,), (0, 0, 0.036), (0, 0, 0))]
    s += link("light_link", shapes(bu, "lamp"), 0.174)
    # The bulb stands on the rear panel's front edge (CALVIN puts it at y 0.132-0.136).
    s += joint("base__light", "fixed", "base_link", "light_link", (p["bulb"][0], max(p["bulb"][1], 0.166), 0.648))

    # Shelf of the sliding cabinet: 0.52 x 0.14 x 0.021, top at 0.441 (where CALVIN's blocks
    # on it rest: at 0.440 they dropped 1 mm on the first step).
    s += link("plank_link", shapes([aabox((px0, 0.02, 0.42), (px1, 0.16, 0.441))], "wood"), 2.84)
    s += joint("base__plank", "fixed", "base_link", "plank_link", (0, 0, 0))
    s += "</robot>\n"
    return s


# ---------------------------------------------------------------- blocks (spec 1.6)
FINGER_MASS = 0.1
# The finger pads' thickness along the closing axis: CALVIN's finger is 6.5 mm thick at z 0.09.
PAD_T = 0.006
# CALVIN's finger outline on its outer side, (z, y) from the finger joint and the closing
# plane, with each slab's depth inward: root to z 0.034 (carried 1.5 mm past it so the two
# slabs overlap at the bend), then to z 0.0906.
FINGER_OUTLINE = [((0.0, 0.027), (0.0355, 0.02126), 0.010),
                  ((0.034, 0.0215), (0.0906, 0.0065), 0.006)]
BLOCKS = {"small": 0.04, "middle": 0.056, "big": 0.08}


def block(name, length):
    m = 1.0
    s = '<?xml version="1.0"?>\n<!-- Generated by assets/tools/generate_urdf.py. -->\n'
    s += f'<robot name="block_{name}">\n'
    s += link("base_link", shapes([("box", (length, 0.04, 0.04), (0, 0, 0), (0, 0, 0))]), m,
              diag=box_inertia(m, length, 0.04, 0.04))
    return s + "</robot>\n"


def main():
    def write(rel, text):
        path = os.path.join(OUT, rel)
        with open(path, "w") as fh:
            fh.write(text)
    write("panda_longer_finger.urdf", panda())
    for n, p in SCENES.items():
        write(f"calvin_table_{n}.urdf", desk(n, p, f"calvin_table_{n}"))
    for n, p in EXTRA.items():
        write(f"table_{n}.urdf", desk(n, p, f"table_{n}"))
    for n, l in BLOCKS.items():
        write(f"block_{n}.urdf", block(n, l))


if __name__ == "__main__":
    main()
