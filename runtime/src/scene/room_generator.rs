//! Seeded procedural rooms: rectangular or L-shaped rooms whose walls (slabs 0.3 m thick) have
//! door and window openings, an optional ceiling, and furniture assembled from primitives with
//! realistic dimensions (including the thin legs that scans miss) — tables, chairs, beds, sofas,
//! desks, cabinets, open shelves, crates, cylinders — placed without interpenetration, plus small
//! objects standing on tables, desks and cabinets.
//!
//! The description ([`RoomDescription`]) is plain data (JSON via serde) and turns into an
//! [`AnalyticScene`] with exact distances. Generator version 2 (version 1: a closed box room with
//! six furniture kinds; datasets record the version).

use super::{AnalyticScene, Shape};
use crate::SplitMix64;
use crate::geometry::Vec3;

/// Kinds of furniture.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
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
    /// A bed: frame on short legs, mattress, headboard.
    Bed,
    /// A sofa: base, back and two arms.
    Sofa,
    /// A desk: a top on two side panels.
    Desk,
    /// A small box standing on another piece.
    Item,
}

/// The wall an opening is in: 0 = y = 0, 1 = y = max, 2 = x = 0, 3 = x = max.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Opening {
    /// Which wall (0: y = 0, 1: y = max, 2: x = 0, 3: x = max).
    pub wall: u8,
    /// True for a door (from the floor), false for a window.
    pub door: bool,
    /// Start along the wall (x for walls 0/1, y for 2/3), metres.
    pub start: f64,
    /// Width along the wall, metres.
    pub width: f64,
    /// Bottom height, metres (0 for doors).
    pub bottom: f64,
    /// Height, metres.
    pub height: f64,
}

/// The current generator version (recorded in datasets).
pub const ROOM_GENERATOR_VERSION: u32 = 2;
/// Wall, floor and ceiling slab thickness, metres (thicker than the ground-truth box's padding
/// plus the truncation band at 4 cm voxels, so no outer face enters the ground truth).
pub const WALL_THICKNESS: f64 = 0.3;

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
    /// Height of the surface it stands on (0 = the floor), metres.
    #[serde(default)]
    pub base: f64,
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
    /// Doors and windows.
    #[serde(default)]
    pub openings: Vec<Opening>,
    /// The solid corner block that makes the room L-shaped: `[x0, y0, x1, y1]` on the floor.
    #[serde(default)]
    pub corner: Option<[f64; 4]>,
    /// Whether the room has a ceiling.
    #[serde(default = "yes")]
    pub ceiling: bool,
}

fn yes() -> bool {
    true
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
        let base = self.base;
        let cub = |x: f64, y: f64, z: f64, hx: f64, hy: f64, hz: f64| Shape::Cuboid {
            centre: Vec3::new(x, y, z + base),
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
            FurnitureKind::Cabinet | FurnitureKind::Crate | FurnitureKind::Item => {
                vec![cub(cx, cy, h / 2.0, w / 2.0, d / 2.0, h / 2.0)]
            }
            FurnitureKind::Bed => {
                // Legs 0.1 m, frame to 0.3 m, mattress to 0.5 m, headboard along −y to full height.
                let mut v = legs(0.04, 0.1).to_vec();
                v.push(cub(cx, cy, 0.2, w / 2.0, d / 2.0, 0.1));
                v.push(cub(cx, cy + 0.05, 0.4, w / 2.0 - 0.03, d / 2.0 - 0.05, 0.1));
                v.push(cub(cx, cy - d / 2.0 + 0.03, h / 2.0, w / 2.0, 0.03, h / 2.0));
                v
            }
            FurnitureKind::Sofa => {
                // Base to 0.42 m, back along +y, arms along ±x.
                let mut v = vec![cub(cx, cy, 0.21, w / 2.0, d / 2.0, 0.21)];
                v.push(cub(cx, cy + d / 2.0 - 0.1, (0.42 + h) / 2.0, w / 2.0, 0.1, (h - 0.42) / 2.0));
                for sx in [-1.0, 1.0] {
                    v.push(cub(cx + sx * (w / 2.0 - 0.09), cy - 0.1, 0.55, 0.09, d / 2.0 - 0.1, 0.13));
                }
                v
            }
            FurnitureKind::Desk => {
                let t = 0.03;
                vec![
                    cub(cx, cy, h - t / 2.0, w / 2.0, d / 2.0, t / 2.0),
                    cub(cx - w / 2.0 + 0.02, cy, (h - t) / 2.0, 0.02, d / 2.0, (h - t) / 2.0),
                    cub(cx + w / 2.0 - 0.02, cy, (h - t) / 2.0, 0.02, d / 2.0, (h - t) / 2.0),
                ]
            }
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
                vec![Shape::Cylinder { centre: Vec3::new(cx, cy, base + h / 2.0), radius: w.min(d) / 2.0, half_height: h / 2.0 }]
            }
        }
    }
}

impl RoomDescription {
    /// A seeded random room 2.5–8 m across and 2.4–3.0 m high — L-shaped in about 40 % of the
    /// rooms at least 3.5 m each way, with a ceiling in 85 % — with one door, up to two windows,
    /// about `density` pieces of furniture per 4 m² of floor (none overlapping, 5 cm clearance,
    /// all inside the room) and small objects on some tables, desks and cabinets.
    pub fn generate(seed: u64, density: f64) -> RoomDescription {
        let mut rng = SplitMix64::new(seed);
        let size = [uniform(&mut rng, 2.5, 8.0), uniform(&mut rng, 2.5, 8.0), uniform(&mut rng, 2.4, 3.0)];
        let [sx, sy, sz] = size;
        let corner = (sx >= 3.5 && sy >= 3.5 && rng.unit_f64() < 0.4).then(|| {
            let (cw, cd) = (tenth_mm(uniform(&mut rng, 0.3, 0.45) * sx), tenth_mm(uniform(&mut rng, 0.3, 0.45) * sy));
            match rng.below(4) {
                0 => [0.0, 0.0, cw, cd],
                1 => [sx - cw, 0.0, sx, cd],
                2 => [0.0, sy - cd, cw, sy],
                _ => [sx - cw, sy - cd, sx, sy],
            }
        });
        let ceiling = rng.unit_f64() < 0.85;
        // The span of a wall covered by the corner block, if any.
        let blocked = |wall: u8| -> Option<(f64, f64)> {
            let [x0, y0, x1, y1] = corner?;
            match wall {
                0 if y0 <= 0.0 => Some((x0, x1)),
                1 if y1 >= sy => Some((x0, x1)),
                2 if x0 <= 0.0 => Some((y0, y1)),
                3 if x1 >= sx => Some((y0, y1)),
                _ => None,
            }
        };
        let mut openings: Vec<Opening> = Vec::new();
        let windows = rng.below(3);
        for n in 0..1 + windows {
            let door = n == 0;
            // Doors avoid the +y wall, where cabinets and shelves stand.
            let wall = if door { [0u8, 2, 3][rng.below(3)] } else { rng.below(4) as u8 };
            let len = if wall < 2 { sx } else { sy };
            let (width, bottom, height) = if door {
                (uniform(&mut rng, 0.8, 1.0), 0.0, uniform(&mut rng, 2.0, 2.15).min(sz - 0.1))
            } else {
                let b = uniform(&mut rng, 0.8, 1.0);
                (uniform(&mut rng, 0.8, 1.6), b, uniform(&mut rng, 1.0, 1.3).min(sz - b - 0.15))
            };
            if len < width + 0.6 || height <= 0.3 {
                continue;
            }
            let start = uniform(&mut rng, 0.3, len - width - 0.3);
            let o = Opening { wall, door, start, width, bottom, height };
            let clear = openings
                .iter()
                .filter(|p| p.wall == wall)
                .all(|p| start > p.start + p.width + 0.3 || start + width + 0.3 < p.start);
            let free = blocked(wall).is_none_or(|(a, b)| start > b + 0.1 || start + width + 0.1 < a);
            if clear && free {
                openings.push(o);
            }
        }
        let target = ((sx * sy / 4.0) * density.max(0.0)).round() as usize;
        let mut furniture: Vec<Furniture> = Vec::new();
        let block = corner.map(|[x0, y0, x1, y1]| Furniture {
            kind: FurnitureKind::Cabinet,
            centre: [(x0 + x1) / 2.0, (y0 + y1) / 2.0],
            size: [x1 - x0, y1 - y0, sz],
            base: 0.0,
        });
        // Doors keep 0.9 m in front of them clear.
        let keep_clear: Vec<Furniture> = openings
            .iter()
            .filter(|o| o.door)
            .map(|o| {
                let (c, w) = (o.start + o.width / 2.0, o.width);
                let (centre, fs) = match o.wall {
                    0 => ([c, 0.45], [w, 0.9]),
                    1 => ([c, sy - 0.45], [w, 0.9]),
                    2 => ([0.45, c], [0.9, w]),
                    _ => ([sx - 0.45, c], [0.9, w]),
                };
                Furniture { kind: FurnitureKind::Crate, centre, size: [fs[0], fs[1], 2.0], base: 0.0 }
            })
            .collect();
        let obstacles: Vec<Furniture> = block.into_iter().chain(keep_clear).collect();
        let kinds = [
            FurnitureKind::Table,
            FurnitureKind::Chair,
            FurnitureKind::Cabinet,
            FurnitureKind::Shelf,
            FurnitureKind::Crate,
            FurnitureKind::Cylinder,
            FurnitureKind::Bed,
            FurnitureKind::Sofa,
            FurnitureKind::Desk,
        ];
        let mut tries = 0;
        while furniture.len() < target && tries < 50 * (target + 1) {
            tries += 1;
            let kind = kinds[rng.below(kinds.len())];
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
                FurnitureKind::Bed => [uniform(&mut rng, 0.9, 1.8), uniform(&mut rng, 1.9, 2.1), uniform(&mut rng, 0.8, 1.1)],
                FurnitureKind::Sofa => [uniform(&mut rng, 1.4, 2.4), uniform(&mut rng, 0.8, 1.0), uniform(&mut rng, 0.75, 0.9)],
                FurnitureKind::Desk => [uniform(&mut rng, 1.0, 1.6), uniform(&mut rng, 0.6, 0.8), uniform(&mut rng, 0.72, 0.76)],
                FurnitureKind::Item => [0.2, 0.2, 0.2],
            };
            // Cabinets, shelves, beds (headboard) and sofas (back) go against a wall.
            let against_wall = matches!(kind, FurnitureKind::Cabinet | FurnitureKind::Shelf | FurnitureKind::Sofa);
            let x = uniform(&mut rng, s[0] / 2.0 + 0.05, sx - s[0] / 2.0 - 0.05);
            let y = if against_wall {
                sy - s[1] / 2.0 - 0.01
            } else if kind == FurnitureKind::Bed {
                s[1] / 2.0 + 0.01
            } else {
                uniform(&mut rng, s[1] / 2.0 + 0.05, sy - s[1] / 2.0 - 0.05)
            };
            let piece = Furniture { kind, centre: [x, y], size: s, base: 0.0 };
            let ok = x - s[0] / 2.0 > 0.0 && x + s[0] / 2.0 < sx && y - s[1] / 2.0 > 0.0 && y + s[1] / 2.0 < sy && s[2] < sz;
            if ok && furniture.iter().chain(&obstacles).all(|f| !overlaps(f, &piece, 0.05)) {
                furniture.push(piece);
            }
        }
        // Small objects on tables, desks and low cabinets.
        let supports: Vec<Furniture> = furniture
            .iter()
            .copied()
            .filter(|f| {
                matches!(f.kind, FurnitureKind::Table | FurnitureKind::Desk)
                    || (f.kind == FurnitureKind::Cabinet && f.size[2] <= 1.2)
            })
            .collect();
        for f in supports {
            if rng.unit_f64() >= 0.6 {
                continue;
            }
            let mut on_top: Vec<Furniture> = Vec::new();
            for _ in 0..1 + rng.below(2) {
                let s = [uniform(&mut rng, 0.1, 0.3), uniform(&mut rng, 0.1, 0.3), uniform(&mut rng, 0.05, 0.3)];
                let (lo, hi) = f.footprint();
                if hi[0] - lo[0] < s[0] + 0.1 || hi[1] - lo[1] < s[1] + 0.1 || f.size[2] + s[2] >= sz {
                    continue;
                }
                let c = [
                    uniform(&mut rng, lo[0] + s[0] / 2.0 + 0.05, hi[0] - s[0] / 2.0 - 0.05),
                    uniform(&mut rng, lo[1] + s[1] / 2.0 + 0.05, hi[1] - s[1] / 2.0 - 0.05),
                ];
                let item = Furniture { kind: FurnitureKind::Item, centre: c, size: s, base: f.size[2] };
                if on_top.iter().all(|o| !overlaps(o, &item, 0.02)) {
                    on_top.push(item);
                }
            }
            furniture.extend(on_top);
        }
        RoomDescription { seed, size, furniture, openings, corner, ceiling }
    }

    /// The part of the floor a camera may walk on: the room, or for an L-shaped room the larger
    /// rectangle beside the corner block (`(lo, hi)` corners, metres, z from floor to ceiling).
    pub fn walkable(&self) -> (Vec3, Vec3) {
        let [sx, sy, sz] = self.size;
        let Some([x0, y0, x1, y1]) = self.corner else {
            return (Vec3::new(0.0, 0.0, 0.0), Vec3::new(sx, sy, sz));
        };
        // Beside the block along x or along y: keep the larger free rectangle.
        let along_y = if y0 <= 0.0 { (y1, sy) } else { (0.0, y0) };
        let along_x = if x0 <= 0.0 { (x1, sx) } else { (0.0, x0) };
        if (along_y.1 - along_y.0) * sx >= (along_x.1 - along_x.0) * sy {
            (Vec3::new(0.0, along_y.0, 0.0), Vec3::new(sx, along_y.1, sz))
        } else {
            (Vec3::new(along_x.0, 0.0, 0.0), Vec3::new(along_x.1, sy, sz))
        }
    }

    /// The room as an analytic scene: floor, walls with their openings, ceiling, the corner block
    /// of an L-shaped room, and every piece of furniture.
    pub fn scene(&self) -> AnalyticScene {
        let [sx, sy, sz] = self.size;
        let t = WALL_THICKNESS;
        let slab = |lo: [f64; 3], hi: [f64; 3]| Shape::Cuboid {
            centre: Vec3::new((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, (lo[2] + hi[2]) / 2.0),
            half: Vec3::new((hi[0] - lo[0]) / 2.0, (hi[1] - lo[1]) / 2.0, (hi[2] - lo[2]) / 2.0),
        };
        let mut shapes = vec![slab([-t, -t, -t], [sx + t, sy + t, 0.0])];
        let mut albedo = vec![FLOOR_ALBEDO];
        if self.ceiling {
            shapes.push(slab([-t, -t, sz], [sx + t, sy + t, sz + t]));
            albedo.push(CEILING_ALBEDO);
        }
        // Walls 0/1 span x in [−t, sx + t]; walls 2/3 span y in [0, sy]. Openings split them.
        for wall in 0..4u8 {
            let (a, b) = if wall < 2 { (-t, sx + t) } else { (0.0, sy) };
            let piece = |u0: f64, u1: f64, z0: f64, z1: f64| match wall {
                0 => slab([u0, -t, z0], [u1, 0.0, z1]),
                1 => slab([u0, sy, z0], [u1, sy + t, z1]),
                2 => slab([-t, u0, z0], [0.0, u1, z1]),
                _ => slab([sx, u0, z0], [sx + t, u1, z1]),
            };
            let mut ops: Vec<&Opening> = self.openings.iter().filter(|o| o.wall == wall).collect();
            ops.sort_by(|p, q| p.start.total_cmp(&q.start));
            let mut cursor = a;
            for o in ops {
                if o.start > cursor {
                    shapes.push(piece(cursor, o.start, 0.0, sz));
                }
                if o.bottom > 0.0 {
                    shapes.push(piece(o.start, o.start + o.width, 0.0, o.bottom));
                }
                if o.bottom + o.height < sz {
                    shapes.push(piece(o.start, o.start + o.width, o.bottom + o.height, sz));
                }
                cursor = o.start + o.width;
            }
            if b > cursor {
                shapes.push(piece(cursor, b, 0.0, sz));
            }
        }
        if let Some([x0, y0, x1, y1]) = self.corner {
            shapes.push(slab([x0, y0, 0.0], [x1, y1, sz]));
        }
        albedo.resize(shapes.len(), WALL_ALBEDO);
        for (i, f) in self.furniture.iter().enumerate() {
            let pieces = f.shapes();
            albedo.extend(std::iter::repeat_n(FURNITURE_ALBEDO[i % FURNITURE_ALBEDO.len()], pieces.len()));
            shapes.extend(pieces);
        }
        AnalyticScene { shapes, albedo }
    }
}

/// Linear albedo of the floor (a mid wood).
const FLOOR_ALBEDO: [f32; 3] = [0.30, 0.17, 0.08];
/// Linear albedo of the ceiling.
const CEILING_ALBEDO: [f32; 3] = [0.80, 0.80, 0.78];
/// Linear albedo of the walls (and the corner block of L-shaped rooms).
const WALL_ALBEDO: [f32; 3] = [0.66, 0.62, 0.54];
/// Linear albedos of furniture, by piece in description order.
const FURNITURE_ALBEDO: [[f32; 3]; 6] =
    [[0.45, 0.25, 0.10], [0.10, 0.20, 0.45], [0.50, 0.08, 0.06], [0.12, 0.35, 0.12], [0.75, 0.60, 0.10], [0.20, 0.20, 0.22]];

/// True if the footprints of `a` and `b`, grown by `clearance`, intersect.
pub fn overlaps(a: &Furniture, b: &Furniture, clearance: f64) -> bool {
    let ((alo, ahi), (blo, bhi)) = (a.footprint(), b.footprint());
    (0..2).all(|k| alo[k] - clearance < bhi[k] && blo[k] - clearance < ahi[k])
}
