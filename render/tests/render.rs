//! The renderer on whatever adapter this machine has (Mesa's lavapipe/llvmpipe without a GPU).

use playtable_render::{CameraSpec, Item, Layer, Lens, Material, Pattern, Renderer, Shape};

fn translation(x: f32, y: f32, z: f32) -> [f32; 16] {
    [
        1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, x, y, z, 1.0,
    ]
}

/// A plain item of the moving layer.
fn moving_item(shape: Shape, world_from_item: [f32; 16], rgb: [f32; 3]) -> Item {
    Item {
        shape,
        world_from_item,
        material: plain(rgb),
        layer: Layer::Moving,
    }
}

fn plain(rgb: [f32; 3]) -> Material {
    Material {
        color: [rgb[0], rgb[1], rgb[2], 1.0],
        pattern: Pattern::Plain,
    }
}

#[test]
fn depth_and_colour_where_geometry_says() {
    let mut r = Renderer::new().expect("an adapter (run scripts/setup.sh)");
    // A red 0.2 m cube 2 m in front of a camera looking down -z... here along +x.
    let items = [
        Item {
            shape: Shape::Box([0.2, 0.2, 0.2]),
            world_from_item: translation(2.0, 0.0, 0.0),
            material: plain([1.0, 0.0, 0.0]),
            layer: Layer::Moving,
        },
        Item {
            shape: Shape::Sphere(0.1),
            world_from_item: translation(3.0, 0.5, 0.0),
            material: plain([0.0, 0.0, 1.0]),
            layer: Layer::Moving,
        },
    ];
    let cams = [
        CameraSpec::look_at(
            Lens::new(64, 48, 40.0, 0.01, 10.0),
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
        ),
        CameraSpec::look_at(
            Lens::new(30, 30, 60.0, 0.01, 5.0),
            [2.0, 0.0, 1.0],
            [2.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
        ),
    ];
    let frames = r.render(&items, &cams).unwrap();
    let f = &frames[0];
    assert_eq!(
        (f.width, f.height, f.rgb.len(), f.depth.len()),
        (64, 48, 64 * 48 * 3, 64 * 48)
    );
    // The cube's near face is at x = 1.9: depth along the optical axis is 1.9 at the centre.
    let (cx, cy) = (32usize, 24usize);
    let d = f.depth[cy * 64 + cx];
    assert!((d - 1.9).abs() < 0.005, "centre depth {d}");
    let px = &f.rgb[(cy * 64 + cx) * 3..(cy * 64 + cx) * 3 + 3];
    assert!(
        px[0] > 100 && px[1] < 30 && px[2] < 30,
        "centre colour {px:?}"
    );
    // Background reads the far plane.
    assert_eq!(f.depth[0], 10.0);
    // The sphere (centre (3, 0.5, 0)) projects left of centre: +y is image left when looking
    // along +x with z up.
    let (p, depth) = cams[0].project([3.0, 0.5, 0.0]).unwrap();
    let (sx, sy) = (p[0] as usize, p[1] as usize);
    assert!(sx < cx, "sphere column {sx}");
    let sd = f.depth[sy * 64 + sx];
    // Analytic: the ray through that pixel's centre meets the sphere (radius 0.1) at depth t·1
    // along +x (the optical axis), where the camera frame is x right = -y world, y up = z.
    let k = cams[0].intrinsics();
    let (u, v) = (
        (sx as f32 + 0.5 - k.cx) / k.fx,
        -((sy as f32 + 0.5 - k.cy) / k.fy),
    );
    let dir = [1.0f32, -u, v];
    let (c, r) = ([3.0f32, 0.5, 0.0], 0.1f32);
    let b = dir.iter().zip(&c).map(|(d, c)| d * c).sum::<f32>();
    let a = dir.iter().map(|d| d * d).sum::<f32>();
    let cc = c.iter().map(|c| c * c).sum::<f32>() - r * r;
    let t = (b - (b * b - a * cc).sqrt()) / a;
    assert!(
        (sd - t).abs() < 0.005,
        "sphere depth {sd} vs analytic {t} (centre depth {depth})"
    );
    let spx = &f.rgb[(sy * 64 + sx) * 3..(sy * 64 + sx) * 3 + 3];
    assert!(spx[2] > 100 && spx[0] < 30, "sphere colour {spx:?}");
    // Second camera looks straight down on the cube's top face (z = 0.1) from z = 1.
    let g = &frames[1];
    let d = g.depth[15 * 30 + 15];
    assert!((d - 0.9).abs() < 0.005, "top-down depth {d}");
}

#[test]
fn same_input_renders_bit_identical_images() {
    let mut r = Renderer::new().expect("an adapter");
    let items = [Item {
        shape: Shape::Capsule {
            radius: 0.05,
            length: 0.2,
        },
        world_from_item: translation(1.0, 0.1, 0.0),
        material: Material {
            color: [0.7, 0.5, 0.3, 1.0],
            pattern: Pattern::Wood,
        },
        layer: Layer::Moving,
    }];
    let cams = [CameraSpec::look_at(
        Lens::new(50, 40, 45.0, 0.01, 4.0),
        [0.0, 0.0, 0.2],
        [1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
    )];
    let a = r.render(&items, &cams).unwrap();
    let b = r.render(&items, &cams).unwrap();
    assert_eq!(a, b);
    let mut fresh = Renderer::new().unwrap();
    assert_eq!(a, fresh.render(&items, &cams).unwrap());
    assert!(a[0].rgb.iter().any(|&v| v != a[0].rgb[0]), "image is blank");
}

#[test]
fn cameras_of_one_size_each_get_their_own_image() {
    let mut r = Renderer::new().expect("an adapter");
    let items = [Item {
        shape: Shape::Box([0.2, 0.2, 0.2]),
        world_from_item: translation(2.0, 0.0, 0.0),
        material: plain([0.0, 1.0, 0.0]),
        layer: Layer::Moving,
    }];
    let lens = Lens::new(20, 20, 40.0, 0.01, 10.0);
    let near = CameraSpec::look_at(lens, [0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
    let far = CameraSpec::look_at(lens, [-1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
    let frames = r.render(&items, &[near, far]).unwrap();
    assert!((frames[0].depth[10 * 20 + 10] - 1.9).abs() < 0.005);
    assert!((frames[1].depth[10 * 20 + 10] - 2.9).abs() < 0.005);
}

#[test]
fn bad_cameras_are_refused() {
    let mut r = Renderer::new().expect("an adapter");
    let cams = [CameraSpec::look_at(
        Lens::new(10, 10, 200.0, 0.01, 4.0),
        [0.0; 3],
        [1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
    )];
    let e = r.render(&[], &cams).unwrap_err().to_string();
    assert!(e.contains("camera 0: field of view"), "{e}");
}

#[test]
fn coplanar_faces_show_fixed_then_resting_then_plain_surfaces_first_then_the_nearer_item_then_the_first(
) {
    // Depth ties go to what is drawn first: fixed items before resting ones before moving
    // ones (so that a kept background of the first layers is exact), then plain surfaces before wood before the
    // checker floor, then the item whose centre is nearer the first camera (front to back:
    // the orders that keep a software rasterizer from shading what is then covered), then
    // the item that comes first.
    let wood = Material {
        color: [0.0, 0.0, 1.0, 1.0],
        pattern: Pattern::Wood,
    };
    let red = moving_item(
        Shape::Box([0.4, 0.4, 0.4]),
        translation(2.0, 0.0, 0.0),
        [1.0, 0.0, 0.0],
    );
    let blue = Item {
        material: wood,
        ..red
    };
    let green = Item {
        material: plain([0.0, 1.0, 0.0]),
        ..red
    };
    let cam = [CameraSpec::look_at(
        Lens::new(16, 16, 30.0, 0.01, 10.0),
        [0.0, 0.0, 0.0],
        [2.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
    )];
    let mut r = Renderer::new().expect("an adapter");
    let centre =
        |f: &playtable_render::Frame| f.rgb[(8 * 16 + 8) * 3..(8 * 16 + 8) * 3 + 3].to_vec();
    // A green box of the same size a little higher, its centre farther from the camera,
    // the two front faces in one plane (the same depth, bit for bit, at the centre pixel).
    let far_green = Item {
        world_from_item: translation(2.0, 0.0, 0.1),
        material: plain([0.0, 1.0, 0.0]),
        ..red
    };
    let fixed_blue = Item {
        layer: Layer::Fixed,
        world_from_item: translation(2.0, 0.0, 0.1),
        ..blue
    };
    let resting_red = Item {
        layer: Layer::Resting,
        ..red
    };
    let resting_far_blue = Item {
        layer: Layer::Resting,
        world_from_item: translation(2.0, 0.0, 0.1),
        ..blue
    };
    for (items, want, what) in [
        ([far_green, red], 0, "nearer red after far green"),
        ([red, blue], 0, "plain red before wood blue"),
        ([blue, red], 0, "plain red, listed after wood blue"),
        ([red, green], 0, "red listed first of two plain"),
        ([green, red], 1, "green listed first of two plain"),
        (
            [red, fixed_blue],
            2,
            "fixed wood blue, listed after moving plain red",
        ),
        (
            [far_green, fixed_blue],
            2,
            "fixed blue, farther than moving green",
        ),
        (
            [far_green, resting_far_blue],
            2,
            "resting wood blue, farther than moving plain green",
        ),
        (
            [resting_red, fixed_blue],
            2,
            "fixed wood blue, listed after resting plain red",
        ),
    ] {
        let px = centre(&r.render(&items, &cam).unwrap()[0]);
        let others: Vec<u8> = (0..3).filter(|c| *c != want).map(|c| px[c]).collect();
        assert!(
            px[want] > 100 && others.iter().all(|v| *v < 30),
            "{what}: seen {px:?}"
        );
    }
}

#[test]
fn views_rendered_together_equal_each_alone() {
    use playtable_render::{Lighting, View};
    let a = [Item {
        shape: Shape::Cylinder {
            radius: 0.1,
            length: 0.3,
        },
        world_from_item: translation(1.5, 0.0, 0.0),
        material: Material {
            color: [0.8, 0.6, 0.3, 1.0],
            pattern: Pattern::Wood,
        },
        layer: Layer::Moving,
    }];
    let b = [Item {
        shape: Shape::Box([5.0, 5.0, 0.1]),
        world_from_item: translation(0.0, 0.0, -0.5),
        material: Material {
            color: [1.0, 1.0, 1.0, 1.0],
            pattern: Pattern::Checker,
        },
        layer: Layer::Moving,
    }];
    let lens = Lens::new(32, 24, 50.0, 0.01, 6.0);
    let cams = [
        CameraSpec::look_at(lens, [0.0, 0.0, 0.2], [1.5, 0.0, 0.0], [0.0, 0.0, 1.0]),
        CameraSpec::look_at(
            Lens::new(20, 20, 60.0, 0.01, 6.0),
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -0.5],
            [1.0, 0.0, 0.0],
        ),
    ];
    let dim = Lighting {
        toward_light: [0.0, 0.3, 1.0],
        ambient: 0.2,
    };
    let mut r = Renderer::new().expect("an adapter");
    let alone_a = r.render(&a, &cams).unwrap();
    r.set_lighting(dim);
    let alone_b = r.render(&b, &cams[1..]).unwrap();
    let together = r
        .render_many(&[
            View {
                items: &a,
                cameras: &cams,
                lighting: Lighting::default(),
            },
            View {
                items: &b,
                cameras: &cams[1..],
                lighting: dim,
            },
        ])
        .unwrap();
    assert_eq!(together, vec![alone_a, alone_b]);
    let stats = r.last_stats();
    // One draw per camera and mesh it may see: view a's second camera, looking down on the
    // checker from above the origin, has the cylinder 1.5 m to its side, out of view.
    assert_eq!(stats.draws, 2, "one draw per camera and mesh in view");
    assert!(stats.triangles > 0);
}

/// A checker floor and a wooden desk box, both fixed, in front of [`still_camera`].
fn floor_and_desk() -> [Item; 2] {
    let floor = Item {
        shape: Shape::Box([6.0, 6.0, 0.1]),
        world_from_item: translation(1.5, 0.0, -0.3),
        material: Material {
            color: [1.0; 4],
            pattern: Pattern::Checker,
        },
        layer: Layer::Fixed,
    };
    let desk = Item {
        shape: Shape::Box([0.6, 1.2, 0.4]),
        world_from_item: translation(2.0, 0.0, 0.0),
        material: Material {
            color: [0.7, 0.5, 0.3, 1.0],
            pattern: Pattern::Wood,
        },
        layer: Layer::Fixed,
    };
    [floor, desk]
}

/// A camera looking at the desk of [`floor_and_desk`] from above and in front.
fn still_camera() -> CameraSpec {
    CameraSpec::look_at(
        Lens::new(48, 40, 60.0, 0.01, 8.0),
        [0.0, 0.0, 0.6],
        [2.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
    )
}

#[test]
fn a_camera_that_stands_still_keeps_its_fixed_items_image_with_the_same_bits() {
    // A still camera keeps the image of the fixed items from its second frame on and draws
    // only the moving items over it; a moving camera never does. Which path a frame takes
    // must not show: every frame equals a fresh renderer's (which draws everything).
    let [floor, desk] = floor_and_desk();
    // A moving box whose front face lies in the desk's front face (x = 1.7): a depth tie
    // the kept image must settle as drawing everything does.
    let moving = |t: f32| {
        [
            Item {
                shape: Shape::Box([0.2, 0.2, 0.2]),
                world_from_item: translation(1.8, -0.3 + 0.15 * t, 0.05),
                material: plain([0.1, 0.2, 0.9]),
                layer: Layer::Moving,
            },
            Item {
                shape: Shape::Sphere(0.12),
                world_from_item: translation(1.2 + 0.1 * t, 0.2, 0.1),
                material: plain([0.9, 0.2, 0.1]),
                layer: Layer::Moving,
            },
        ]
    };
    let still = still_camera();
    let moved = |t: f32| {
        CameraSpec::look_at(
            Lens::new(24, 24, 70.0, 0.01, 8.0),
            [0.5 + 0.05 * t, 0.3, 0.8],
            [2.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
        )
    };
    let mut r = Renderer::new().expect("an adapter");
    let mut kept = Vec::new();
    for frame in 0..5 {
        let t = frame as f32;
        // On frame 3 the desk turns darker: its kept image is stale, so it is drawn anew.
        let desk = if frame == 3 {
            Item {
                material: Material {
                    color: [0.4, 0.3, 0.2, 1.0],
                    pattern: Pattern::Wood,
                },
                ..desk
            }
        } else {
            desk
        };
        let mut items = vec![floor, desk];
        items.extend(moving(t));
        let cams = [still, moved(t)];
        let frames = r.render(&items, &cams).unwrap();
        kept.push(r.last_stats().kept);
        let fresh = Renderer::new().unwrap().render(&items, &cams).unwrap();
        assert_eq!(frames, fresh, "frame {frame}");
        assert!(
            frames[0].rgb.iter().any(|&v| v != frames[0].rgb[0]),
            "frame {frame} is blank"
        );
    }
    // Frame 0 draws everything; frames 1-2 keep (1 builds the kept image); frame 3's desk
    // changed, so it draws everything; frame 4 keeps again. GL never keeps (it cannot copy
    // depth).
    if r.identity().backend == "gl" {
        assert_eq!(kept, [0; 5]);
    } else {
        assert_eq!(kept, [0, 1, 1, 0, 1]);
    }
}

#[test]
fn a_still_camera_keeps_its_resting_items_image_while_they_rest_with_the_same_bits() {
    // Over the fixed items' image, a still camera keeps the image of its fixed and resting
    // items while the resting ones stay where they were (to the rounding grid), and draws
    // only the moving ones over it. Every frame equals a fresh renderer's.
    let [floor, desk] = floor_and_desk();
    // A resting block whose front face lies in the desk's (x = 1.7), and a moving sphere
    // whose surface crosses the block.
    let block = |x: f32, y: f32| Item {
        shape: Shape::Box([0.2, 0.2, 0.2]),
        world_from_item: translation(x, y, 0.05),
        material: plain([0.1, 0.2, 0.9]),
        layer: Layer::Resting,
    };
    let sphere = |t: f32| Item {
        shape: Shape::Sphere(0.12),
        world_from_item: translation(1.65 + 0.01 * t, -0.3 + 0.1 * t, 0.1),
        material: plain([0.9, 0.2, 0.1]),
        layer: Layer::Moving,
    };
    let still = [still_camera()];
    // Per frame: the block's place and the desk's colour. Frame 3 moves the block; frame 5
    // moves it by less than half the grid (the same image); frame 6 darkens the desk.
    let dark = Material {
        color: [0.4, 0.3, 0.2, 1.0],
        pattern: Pattern::Wood,
    };
    let frames = [
        (1.8, -0.2, false),
        (1.8, -0.2, false),
        (1.8, -0.2, false),
        (1.8, 0.1, false),
        (1.8, 0.1, false),
        (1.8, 0.1 + 0.2 * playtable_render::RESTING_GRID, false),
        (1.8, 0.1, true),
    ];
    let mut r = Renderer::new().expect("an adapter");
    let mut draws = Vec::new();
    for (frame, (x, y, darker)) in frames.into_iter().enumerate() {
        let desk = if darker {
            Item {
                material: dark,
                ..desk
            }
        } else {
            desk
        };
        let items = [floor, desk, block(x, y), sphere(frame as f32)];
        let got = r.render(&items, &still).unwrap();
        draws.push(r.last_stats().draws);
        let fresh = Renderer::new().unwrap().render(&items, &still).unwrap();
        assert_eq!(got, fresh, "frame {frame}");
    }
    // Draw calls of the camera's own pass: everything (the floor, the desk, the block, the
    // sphere: 4); over the kept fixed and resting items, the sphere alone; over the kept
    // fixed items, the block and the sphere. Frame 0 draws everything; 1 builds both kept
    // images; 2 reuses; 3 (the block moved) draws over the fixed items' image; 4 keeps the
    // block's new place; 5 (moved within the grid) reuses; 6 (the desk changed) draws
    // everything. GL never keeps.
    if r.identity().backend == "gl" {
        assert_eq!(draws, [4; 7]);
    } else {
        assert_eq!(draws, [4, 1, 1, 2, 1, 1, 4]);
    }
}

#[test]
fn items_out_of_view_are_not_drawn_and_items_half_in_view_are() {
    let cam = [CameraSpec::look_at(
        Lens::new(40, 30, 50.0, 0.05, 6.0),
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
    )];
    // A box whose centre is out of the image to the left but whose right part reaches in;
    // a long box from behind the camera to 1 m in front of it (its centre behind the eye).
    let edge = Item {
        shape: Shape::Box([0.4, 2.0, 0.3]),
        world_from_item: translation(2.0, 1.7, 0.0),
        material: plain([0.0, 1.0, 0.0]),
        layer: Layer::Moving,
    };
    let through = Item {
        shape: Shape::Box([3.0, 0.1, 0.1]),
        world_from_item: translation(-0.4, 0.0, -0.1),
        material: plain([1.0, 0.0, 0.0]),
        layer: Layer::Moving,
    };
    let mut out_of_view = [
        translation(-3.0, 0.0, 0.0),
        translation(8.0, 0.0, 0.0),
        translation(2.0, 5.0, 0.0),
        translation(2.0, 0.0, -4.0),
    ]
    .map(|t| Item {
        shape: Shape::Sphere(0.3),
        world_from_item: t,
        material: plain([0.0, 0.0, 1.0]),
        layer: Layer::Moving,
    })
    .to_vec();
    // A long thin bar across the view just above its top (at depth 2 the top plane is at
    // z = 0.93): the sphere around it reaches deep into the view, the bar itself does not.
    out_of_view.push(Item {
        shape: Shape::Box([0.04, 3.0, 0.04]),
        world_from_item: translation(2.0, 0.0, 1.05),
        material: plain([0.0, 0.0, 1.0]),
        layer: Layer::Moving,
    });
    let mut r = Renderer::new().expect("an adapter");
    let f = &r.render(&[edge, through], &cam).unwrap()[0];
    let seen = r.last_stats();
    let px = |x: usize, y: usize| f.rgb[(y * 40 + x) * 3..(y * 40 + x) * 3 + 3].to_vec();
    // The edge box shows at the left border, the long box below the centre.
    assert!(px(0, 15)[1] > 100 && px(0, 15)[0] < 30, "{:?}", px(0, 15));
    assert!(
        px(20, 26)[0] > 100 && px(20, 26)[1] < 30,
        "{:?}",
        px(20, 26)
    );
    let mut all = vec![edge, through];
    all.extend(out_of_view);
    let g = &r.render(&all, &cam).unwrap()[0];
    assert_eq!(f, g);
    let stats = r.last_stats();
    assert_eq!((stats.draws, stats.triangles), (seen.draws, seen.triangles));
}

#[test]
fn a_still_camera_puts_back_only_where_its_last_frame_drew_with_the_same_bits() {
    // Over its kept image a still camera restores the pixels its last frame drew over and
    // keeps the rest; any stale pixel shows against a fresh renderer's frame. The moving
    // items jump, vanish, come back and reach behind the eye (the whole image then).
    let [floor, desk] = floor_and_desk();
    let sphere =
        |x: f32, y: f32| moving_item(Shape::Sphere(0.1), translation(x, y, 0.3), [0.9, 0.2, 0.1]);
    // From beside the camera (x = 0) to the desk: a corner lies behind the eye.
    let through = moving_item(
        Shape::Box([2.4, 0.05, 0.05]),
        translation(0.9, 0.1, 0.5),
        [0.2, 0.8, 0.2],
    );
    let moving: [Vec<Item>; 8] = [
        vec![sphere(1.8, -0.4)],
        vec![sphere(1.8, -0.4)],
        vec![sphere(1.6, 0.4)],
        vec![],
        vec![sphere(2.0, 0.0), sphere(1.5, -0.2)],
        vec![through],
        vec![sphere(1.8, -0.4)],
        vec![sphere(1.8, -0.35)],
    ];
    let still = [still_camera()];
    let mut r = Renderer::new().expect("an adapter");
    for (frame, m) in moving.iter().enumerate() {
        let mut items = vec![floor, desk];
        items.extend(m.iter().copied());
        let got = r.render(&items, &still).unwrap();
        let fresh = Renderer::new().unwrap().render(&items, &still).unwrap();
        assert_eq!(got, fresh, "frame {frame}");
    }
}
