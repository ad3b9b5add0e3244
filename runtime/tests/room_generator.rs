//! Procedural rooms: seeded, furniture inside the room and not interpenetrating, each piece's
//! primitives within its footprint, and the furniture visible to a handheld scan.

use sgnn_runtime::SplitMix64;
use sgnn_runtime::geometry::Vec3;
use sgnn_runtime::scene::{RoomDescription, Shape, TrajectoryConfig, overlaps};

use crate::support::camera;

/// Axis-aligned bounds of a primitive.
fn bounds(s: &Shape) -> ([f64; 3], [f64; 3]) {
    match *s {
        Shape::Cuboid { centre: c, half: h } => ([c.x - h.x, c.y - h.y, c.z - h.z], [c.x + h.x, c.y + h.y, c.z + h.z]),
        Shape::Cylinder { centre: c, radius: r, half_height: h } => ([c.x - r, c.y - r, c.z - h], [c.x + r, c.y + r, c.z + h]),
        Shape::Sphere { centre: c, radius: r } => ([c.x - r, c.y - r, c.z - r], [c.x + r, c.y + r, c.z + r]),
        Shape::Room { .. } => ([f64::NEG_INFINITY; 3], [f64::INFINITY; 3]),
    }
}

#[test]
fn rooms_are_seeded_inside_and_free_of_interpenetration() {
    let mut pieces = 0;
    for seed in 0..20 {
        let room = RoomDescription::generate(seed, 1.0);
        assert_eq!(room, RoomDescription::generate(seed, 1.0), "seed {seed}");
        let json = serde_json::to_string(&room).expect("json");
        // The description is plain JSON and parses back to the same room (serde_json's default
        // float parser may be 1 ulp off: compare to 1e-12 m).
        let back: RoomDescription = serde_json::from_str(&json).expect("parse");
        let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12);
        assert!(back.seed == room.seed && close(&back.size, &room.size) && back.furniture.len() == room.furniture.len());
        for (a, b) in back.furniture.iter().zip(&room.furniture) {
            assert!(a.kind == b.kind && close(&a.centre, &b.centre) && close(&a.size, &b.size), "{a:?} vs {b:?}");
        }
        let [x, y, z] = room.size;
        assert!((2.5..=8.0).contains(&x) && (2.5..=8.0).contains(&y) && (2.4..=3.0).contains(&z), "{:?}", room.size);
        assert!(!room.furniture.is_empty(), "seed {seed}: empty room");
        for (i, a) in room.furniture.iter().enumerate() {
            let (lo, hi) = a.footprint();
            assert!(lo[0] > 0.0 && lo[1] > 0.0 && hi[0] < x && hi[1] < y && a.size[2] < z, "seed {seed}: {a:?} outside the room");
            for s in a.shapes() {
                let (slo, shi) = bounds(&s);
                assert!(
                    slo[0] >= lo[0] - 1e-9 && slo[1] >= lo[1] - 1e-9 && shi[0] <= hi[0] + 1e-9 && shi[1] <= hi[1] + 1e-9,
                    "{s:?} outside {a:?}"
                );
                assert!(slo[2] >= a.base - 1e-9 && shi[2] <= a.base + a.size[2] + 1e-9, "{s:?} not on its base");
            }
            for b in &room.furniture[i + 1..] {
                // Pieces may share a footprint only when one stands on the other.
                let stacked = (a.base - (b.base + b.size[2])).abs() < 1e-9 || (b.base - (a.base + a.size[2])).abs() < 1e-9;
                assert!(stacked || !overlaps(a, b, 0.0), "seed {seed}: {a:?} overlaps {b:?}");
            }
        }
        pieces += room.furniture.len();
    }
    assert!(pieces > 60, "{pieces} pieces in 20 rooms");
}

#[test]
fn rooms_have_openings_l_shapes_and_objects_on_surfaces() {
    let rooms: Vec<RoomDescription> = (0..40).map(|s| RoomDescription::generate(s, 1.0)).collect();
    let doors = rooms.iter().filter(|r| r.openings.iter().any(|o| o.door)).count();
    let windows = rooms.iter().map(|r| r.openings.iter().filter(|o| !o.door).count()).sum::<usize>();
    let l_shaped = rooms.iter().filter(|r| r.corner.is_some()).count();
    let items = rooms.iter().flat_map(|r| &r.furniture).filter(|f| f.base > 0.0).count();
    let kinds: std::collections::HashSet<_> = rooms.iter().flat_map(|r| r.furniture.iter().map(|f| f.kind)).collect();
    eprintln!(
        "40 rooms: {doors} with a door, {windows} windows, {l_shaped} L-shaped, {items} objects on surfaces, {} kinds",
        kinds.len()
    );
    assert!(doors >= 30 && windows >= 20 && l_shaped >= 5 && items >= 10 && kinds.len() == 10);
    for r in &rooms {
        // Cameras walk outside the corner block; the corner block is solid.
        let (lo, hi) = r.walkable();
        let scene = r.scene();
        let mid = (lo + hi) * 0.5;
        assert!(scene.signed_distance(Vec3::new(mid.x, mid.y, 1.4)) > 0.2, "seed {}: the walkable centre is not free", r.seed);
        if let Some([x0, y0, x1, y1]) = r.corner {
            assert!(scene.signed_distance(Vec3::new((x0 + x1) / 2.0, (y0 + y1) / 2.0, 1.0)) < 0.0);
            assert!(lo.x >= x1 - 1e-9 || hi.x <= x0 + 1e-9 || lo.y >= y1 - 1e-9 || hi.y <= y0 + 1e-9);
        }
        // A ray through the middle of a window leaves the room: nothing within 20 m.
        for o in r.openings.iter().filter(|o| !o.door) {
            let [sx, sy, _] = r.size;
            let (u, z) = (o.start + o.width / 2.0, o.bottom + o.height / 2.0);
            let (target, dir) = match o.wall {
                0 => (Vec3::new(u, 0.0, z), Vec3::new(0.0, -1.0, 0.0)),
                1 => (Vec3::new(u, sy, z), Vec3::new(0.0, 1.0, 0.0)),
                2 => (Vec3::new(0.0, u, z), Vec3::new(-1.0, 0.0, 0.0)),
                _ => (Vec3::new(sx, u, z), Vec3::new(1.0, 0.0, 0.0)),
            };
            let from = target - dir * 0.05;
            let hit = scene.shapes.iter().filter_map(|s| s.intersect(from, dir)).fold(f64::INFINITY, f64::min);
            assert!(hit.is_infinite() || hit > 20.0, "seed {}: window {o:?} is closed (hit at {hit} m)", r.seed);
        }
    }
}

#[test]
fn a_handheld_scan_sees_the_furniture() {
    let room = RoomDescription::generate(3, 1.0);
    let scene = room.scene();
    let [x, y, z] = room.size;
    let walls_only = RoomDescription { furniture: Vec::new(), ..room.clone() }.scene();
    let k = camera();
    let poses = TrajectoryConfig::default().handheld(Vec3::new(0.0, 0.0, 0.0), Vec3::new(x, y, z), 30, &mut SplitMix64::new(1));
    let (mut nearer, mut total) = (0usize, 0usize);
    for p in &poses {
        let with = scene.render_depth(&k, p, 20.0);
        let without = walls_only.render_depth(&k, p, 20.0);
        for (a, b) in with.depth.iter().zip(&without.depth) {
            total += 1;
            // Exact union: furniture can only bring surfaces closer.
            assert!(*a <= *b + 1e-4, "furniture made a surface farther: {a} vs {b}");
            nearer += usize::from(*a < *b - 1e-3);
        }
    }
    let share = nearer as f64 / total as f64;
    eprintln!("furniture covers {:.1} % of the pixels of a 30-frame handheld scan", share * 100.0);
    assert!(share > 0.01, "furniture covers only {:.1} % of the pixels", share * 100.0);
}
