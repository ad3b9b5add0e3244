//! Seeded procedural rooms: a box room with furniture assembled from primitives with realistic
//! dimensions (including the thin legs that scans miss), placed without interpenetration.
//!
//! The description ([`RoomDescription`]) is plain data (JSON via serde) and turns into an
//! [`AnalyticScene`] with exact distances. Doors, windows and L-shaped rooms are not generated yet.

use super::{AnalyticScene, Shape};
use crate::SplitMix64;
use crate::geometry::Vec3;

/// Kinds of furniture.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FurnitureKind {
    /// A top on four thin legs.
    Table,
    /// A seat on four legs with a back.
    Chair,
    /// A closed box against a wall.
    Cabinet,
    /// Open shelves: sides, back and boards.
    Shelf,
    /// A box on the floor.
    Crate,
    /// A cylinder (bin, plant pot, lamp stand).
    Cylinder,
}

/// One piece of furniture: footprint centre `(x, y)` on the floor, size `(width x, depth y,
/// height z)` metres, axis-aligned.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Furniture {
    /// What it is.
    pub kind: FurnitureKind,
    /// Footprint centre on the floor, metres.
    pub centre: [f64; 2],
    /// Width (x), depth (y), height (z), metres.
    pub size: [f64; 3],
}

/// A generated room: interior `0..size` (metres, z up, floor at z = 0) and its furniture.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RoomDescription {
    /// The seed it was generated from.
    pub seed: u64,
    /// Interior size (x, y, z), metres.
    pub size: [f64; 3],
    /// The furniture.
    pub furniture: Vec<Furniture>,
}

/// A uniform value in `lo..hi`, rounded to 0.1 mm (short decimals in the JSON description).
fn uniform(rng: &mut SplitMix64, lo: f64, hi: f64) -> f64 {
    tenth_mm(lo + (hi - lo) * rng.unit_f64())
}

fn tenth_mm(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

impl Furniture {
    /// The footprint as `(min, max)` corners on the floor.
    pub fn footprint(&self) -> ([f64; 2], [f64; 2]) {
        let (hx, hy) = (self.size[0] / 2.0, self.size[1] / 2.0);
        ([self.centre[0] - hx, self.centre[1] - hy], [self.centre[0] + hx, self.centre[1] + hy])
    }

    /// The primitives this piece is made of.
    pub fn shapes(&self) -> Vec<Shape> {
        let [cx, cy] = self.centre;
        let [w, d, h] = self.size;
        let cub = |x: f64, y: f64, z: f64, hx: f64, hy: f64, hz: f64| Shape::Cuboid {
            centre: Vec3::new(x, y, z),
            half: Vec3::new(hx, hy, hz),
        };
        let legs = |leg: f64, top_z: f64| {
            let (lx, ly) = (w / 2.0 - leg, d / 2.0 - leg);
            [(-lx, -ly), (lx, -ly), (-lx, ly), (lx, ly)].map(|(dx, dy)| cub(cx + dx, cy + dy, top_z / 2.0, leg, leg, top_z / 2.0))
        };
        match self.kind {
            FurnitureKind::Table => {
                let t = 0.03;
                let mut v = vec![cub(cx, cy, h - t / 2.0, w / 2.0, d / 2.0, t / 2.0)];
                v.extend(legs(0.025, h - t));
                v
            }
            FurnitureKind::Chair => {
                let seat = 0.45;
                let mut v = vec![cub(cx, cy, seat - 0.02, w / 2.0, d / 2.0, 0.02)];
                v.extend(legs(0.02, seat - 0.04));
                // The back along the +y edge.
                v.push(cub(cx, cy + d / 2.0 - 0.02, (seat + h) / 2.0, w / 2.0, 0.02, (h - seat) / 2.0));
                v
            }
            FurnitureKind::Cabinet | FurnitureKind::Crate => vec![cub(cx, cy, h / 2.0, w / 2.0, d / 2.0, h / 2.0)],
            FurnitureKind::Shelf => {
                let t = 0.02;
                let mut v = vec![
                    cub(cx - w / 2.0 + t / 2.0, cy, h / 2.0, t / 2.0, d / 2.0, h / 2.0),
                    cub(cx + w / 2.0 - t / 2.0, cy, h / 2.0, t / 2.0, d / 2.0, h / 2.0),
                    cub(cx, cy + d / 2.0 - t / 2.0, h / 2.0, w / 2.0, t / 2.0, h / 2.0),
                ];
                let boards = ((h / 0.35).floor() as usize).max(2);
                for i in 0..=boards {
                    let z = (t / 2.0 + i as f64 * (h - t) / boards as f64).min(h - t / 2.0);
                    v.push(cub(cx, cy, z, w / 2.0, d / 2.0, t / 2.0));
                }
                v
            }
            FurnitureKind::Cylinder => {
                vec![Shape::Cylinder { centre: Vec3::new(cx, cy, h / 2.0), radius: w.min(d) / 2.0, half_height: h / 2.0 }]
            }
        }
    }
}

impl RoomDescription {
    /// A seeded random room 2.5–8 m across and 2.4–3.0 m high with about `density` pieces of
    /// furniture per 4 m² of floor, none overlapping (5 cm clearance) and all inside the room.
    pub fn generate(seed: u64, density: f64) -> RoomDescription {
        let mut rng = SplitMix64::new(seed);
        let size = [uniform(&mut rng, 2.5, 8.0), uniform(&mut rng, 2.5, 8.0), uniform(&mut rng, 2.4, 3.0)];
        let target = ((size[0] * size[1] / 4.0) * density.max(0.0)).round() as usize;
        let mut furniture: Vec<Furniture> = Vec::new();
        let mut tries = 0;
        while furniture.len() < target && tries < 50 * (target + 1) {
            tries += 1;
            let kind = [
                FurnitureKind::Table,
                FurnitureKind::Chair,
                FurnitureKind::Cabinet,
                FurnitureKind::Shelf,
                FurnitureKind::Crate,
                FurnitureKind::Cylinder,
            ][rng.below(6)];
            let s = match kind {
                FurnitureKind::Table => [uniform(&mut rng, 0.8, 1.8), uniform(&mut rng, 0.6, 1.0), uniform(&mut rng, 0.7, 0.78)],
                FurnitureKind::Chair => [uniform(&mut rng, 0.42, 0.5), uniform(&mut rng, 0.42, 0.5), uniform(&mut rng, 0.8, 1.0)],
                FurnitureKind::Cabinet => [uniform(&mut rng, 0.5, 1.2), uniform(&mut rng, 0.4, 0.6), uniform(&mut rng, 0.8, 2.0)],
                FurnitureKind::Shelf => [uniform(&mut rng, 0.6, 1.2), uniform(&mut rng, 0.3, 0.4), uniform(&mut rng, 1.0, 2.0)],
                FurnitureKind::Crate => [uniform(&mut rng, 0.3, 0.7), uniform(&mut rng, 0.3, 0.7), uniform(&mut rng, 0.2, 0.6)],
                FurnitureKind::Cylinder => {
                    let r = uniform(&mut rng, 0.15, 0.4);
                    [r, r, uniform(&mut rng, 0.3, 1.6)]
                }
            };
            // Cabinets and shelves go against a wall (their back along +y or −y), the rest anywhere.
            let against_wall = matches!(kind, FurnitureKind::Cabinet | FurnitureKind::Shelf);
            let x = uniform(&mut rng, s[0] / 2.0 + 0.05, size[0] - s[0] / 2.0 - 0.05);
            let y = if against_wall {
                size[1] - s[1] / 2.0 - 0.01
            } else {
                uniform(&mut rng, s[1] / 2.0 + 0.05, size[1] - s[1] / 2.0 - 0.05)
            };
            let piece = Furniture { kind, centre: [x, y], size: s };
            let ok = x - s[0] / 2.0 > 0.0
                && x + s[0] / 2.0 < size[0]
                && y - s[1] / 2.0 > 0.0
                && y + s[1] / 2.0 < size[1]
                && s[2] < size[2];
            if ok && furniture.iter().all(|f| !overlaps(f, &piece, 0.05)) {
                furniture.push(piece);
            }
        }
        RoomDescription { seed, size, furniture }
    }

    /// The room as an analytic scene: the room box (floor, walls, ceiling) and every piece.
    pub fn scene(&self) -> AnalyticScene {
        let [x, y, z] = self.size;
        let mut shapes =
            vec![Shape::Room { centre: Vec3::new(x / 2.0, y / 2.0, z / 2.0), half: Vec3::new(x / 2.0, y / 2.0, z / 2.0) }];
        shapes.extend(self.furniture.iter().flat_map(Furniture::shapes));
        AnalyticScene { shapes }
    }
}

/// True if the footprints of `a` and `b`, grown by `clearance`, intersect.
pub fn overlaps(a: &Furniture, b: &Furniture, clearance: f64) -> bool {
    let ((alo, ahi), (blo, bhi)) = (a.footprint(), b.footprint());
    (0..2).all(|k| alo[k] - clearance < bhi[k] && blo[k] - clearance < ahi[k])
}
