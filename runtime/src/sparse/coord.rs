//! A sparse site: batch index and integer voxel coordinates, packed into a u64 hash key.

/// Bits of the batch index in a packed key.
pub const BATCH_BITS: u32 = 8;
/// Largest batch index.
pub const MAX_BATCH: u32 = (1 << BATCH_BITS) - 1;
/// Bits of each spatial axis in a packed key.
const AXIS_BITS: u32 = 18;
const AXIS_BIAS: i32 = 1 << (AXIS_BITS - 1);
/// Smallest coordinate on any axis (−131 072).
pub const COORD_MIN: i32 = -AXIS_BIAS;
/// Largest coordinate on any axis (131 071: 2.6 km at 2 cm).
pub const COORD_MAX: i32 = AXIS_BIAS - 1;

/// Sorts sites by [`Coord::locality_key`] (Morton order within each batch index).
pub fn sort_for_locality(coords: &mut [Coord]) {
    coords.sort_unstable_by_key(|c| c.locality_key());
}

/// A site of a sparse tensor: batch index and voxel coordinates `(x, y, z)` at its level.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Coord {
    /// Batch index, `0..=MAX_BATCH`.
    pub batch: u32,
    /// Voxel x.
    pub x: i32,
    /// Voxel y.
    pub y: i32,
    /// Voxel z (up, for scenes).
    pub z: i32,
}

/// A coordinate outside the packable range, or a malformed set.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum CoordError {
    /// Outside `COORD_MIN..=COORD_MAX` or batch above `MAX_BATCH`.
    #[error("coordinate {0:?} is outside the packable range (batch ≤ 255, axes −131072..=131071)")]
    OutOfRange(Coord),
    /// The same site appears twice.
    #[error("duplicate coordinate {coord:?} at rows {first} and {second}")]
    Duplicate {
        /// The site.
        coord: Coord,
        /// Its first row.
        first: usize,
        /// Its second row.
        second: usize,
    },
    /// More rows than a `u32` row index holds.
    #[error("{0} sites exceed the u32 row index")]
    TooMany(usize),
}

impl Coord {
    /// A coordinate.
    pub const fn new(batch: u32, x: i32, y: i32, z: i32) -> Coord {
        Coord { batch, x, y, z }
    }

    /// The spatial part.
    pub fn xyz(self) -> [i32; 3] {
        [self.x, self.y, self.z]
    }

    /// The packed key: batch in the top 8 bits, then x, y, z in 18 biased bits each.
    pub fn key(self) -> Result<u64, CoordError> {
        let ok = |c: i32| (COORD_MIN..=COORD_MAX).contains(&c);
        if self.batch > MAX_BATCH || !ok(self.x) || !ok(self.y) || !ok(self.z) {
            return Err(CoordError::OutOfRange(self));
        }
        Ok(self.key_unchecked())
    }

    /// The key of a coordinate already known to be in range.
    #[inline]
    pub(crate) fn key_unchecked(self) -> u64 {
        let a = |c: i32| (c + AXIS_BIAS) as u32 as u64 & ((1 << AXIS_BITS) - 1);
        ((self.batch as u64) << (3 * AXIS_BITS)) | (a(self.x) << (2 * AXIS_BITS)) | (a(self.y) << AXIS_BITS) | a(self.z)
    }

    /// The key of `self + (dx, dy, dz)`, or `None` if that leaves the range.
    #[inline]
    pub(crate) fn offset_key(self, d: [i32; 3]) -> Option<u64> {
        let c = Coord::new(self.batch, self.x + d[0], self.y + d[1], self.z + d[2]);
        let ok = |c: i32| (COORD_MIN..=COORD_MAX).contains(&c);
        (ok(c.x) && ok(c.y) && ok(c.z)).then(|| c.key_unchecked())
    }

    /// The site one level coarser: `floor(c / 2)` on each axis.
    #[inline]
    pub fn parent(self) -> Coord {
        Coord::new(self.batch, self.x.div_euclid(2), self.y.div_euclid(2), self.z.div_euclid(2))
    }

    /// Child `o` (0..8, bit 0 = x, bit 1 = y, bit 2 = z) one level finer: `2c + (ox, oy, oz)`.
    #[inline]
    pub fn child(self, o: usize) -> Coord {
        let b = |bit: usize| ((o >> bit) & 1) as i32;
        Coord::new(self.batch, 2 * self.x + b(0), 2 * self.y + b(1), 2 * self.z + b(2))
    }

    /// A sort key for memory locality: batch, then 8³ blocks in Morton (z-order) order, then the
    /// voxels of a block in Morton order. Sorting a set by it keeps the 27 neighbours of a site
    /// close in memory, which is what makes gathers cheap (see [`sort_for_locality`]).
    pub fn locality_key(self) -> u128 {
        let spread = |v: u32| -> u128 {
            let mut out = 0u128;
            for bit in 0..32 {
                out |= (((v >> bit) & 1) as u128) << (3 * bit);
            }
            out
        };
        let u = |c: i32| (c as i64 - COORD_MIN as i64) as u32;
        let m = spread(u(self.x)) | (spread(u(self.y)) << 1) | (spread(u(self.z)) << 2);
        ((self.batch as u128) << 100) | m
    }

    /// Which child of its parent this site is (0..8, as in [`Coord::child`]).
    #[inline]
    pub fn child_index(self) -> usize {
        (self.x.rem_euclid(2) | (self.y.rem_euclid(2) << 1) | (self.z.rem_euclid(2) << 2)) as usize
    }
}
