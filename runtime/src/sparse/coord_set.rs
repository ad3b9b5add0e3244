//! A set of sparse sites with a hash index (coordinate → row).

use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

use rustc_hash::FxHashMap;

use super::{Coord, CoordError};

static NEXT_ID: AtomicU64 = AtomicU64::new(1);

/// The active sites of a sparse tensor at one level, in row order, with an index from packed
/// coordinate key to row.
///
/// Every set gets a process-unique [`CoordSet::id`], so kernel maps between sets can be cached.
/// A set made from sorted coordinates ([`CoordSet::from_sorted`]) builds its index on the first
/// lookup, so a scene-sized set that is only iterated never holds one.
#[derive(Debug)]
pub struct CoordSet {
    coords: Vec<Coord>,
    index: OnceLock<FxHashMap<u64, u32>>,
    stride: u32,
    id: u64,
}

impl CoordSet {
    /// A set of `coords` in this row order, at tensor stride `stride` (1 = full resolution).
    /// Duplicates and coordinates outside the packable range are errors.
    pub fn new(coords: Vec<Coord>, stride: u32) -> Result<CoordSet, CoordError> {
        if coords.len() > u32::MAX as usize - 1 {
            return Err(CoordError::TooMany(coords.len()));
        }
        let mut index = FxHashMap::with_capacity_and_hasher(coords.len(), Default::default());
        for (row, &c) in coords.iter().enumerate() {
            if let Some(first) = index.insert(c.key()?, row as u32) {
                return Err(CoordError::Duplicate { coord: c, first: first as usize, second: row });
            }
        }
        Ok(CoordSet { coords, index: OnceLock::from(index), stride, id: NEXT_ID.fetch_add(1, Ordering::Relaxed) })
    }

    /// [`CoordSet::new`] for `coords` in strictly increasing order (which also makes them
    /// distinct), without building the index until a lookup needs it; `None` if they are not
    /// strictly increasing. Coordinates outside the packable range are errors.
    pub fn from_sorted(coords: Vec<Coord>, stride: u32) -> Result<Option<CoordSet>, CoordError> {
        if coords.len() > u32::MAX as usize - 1 {
            return Err(CoordError::TooMany(coords.len()));
        }
        if !coords.windows(2).all(|w| w[0] < w[1]) {
            return Ok(None);
        }
        for c in &coords {
            c.key()?;
        }
        Ok(Some(CoordSet { coords, index: OnceLock::new(), stride, id: NEXT_ID.fetch_add(1, Ordering::Relaxed) }))
    }

    fn index(&self) -> &FxHashMap<u64, u32> {
        self.index.get_or_init(|| self.coords.iter().enumerate().map(|(row, c)| (c.key_unchecked(), row as u32)).collect())
    }

    /// The row of `c` if the set is sorted ([`CoordSet::from_sorted`] or any set whose
    /// coordinates increase), by binary search: no index needed.
    pub fn find_sorted(&self, c: Coord) -> Option<u32> {
        self.coords.binary_search(&c).ok().map(|r| r as u32)
    }

    /// Number of sites.
    pub fn len(&self) -> usize {
        self.coords.len()
    }

    /// True if there are no sites.
    pub fn is_empty(&self) -> bool {
        self.coords.is_empty()
    }

    /// The sites in row order.
    pub fn coords(&self) -> &[Coord] {
        &self.coords
    }

    /// Tensor stride relative to full resolution.
    pub fn stride(&self) -> u32 {
        self.stride
    }

    /// The process-unique identity of this set (for map caching).
    pub fn id(&self) -> u64 {
        self.id
    }

    /// The row of `c`, if present.
    pub fn find(&self, c: Coord) -> Option<u32> {
        self.index().get(&c.key().ok()?).copied()
    }

    #[inline]
    pub(crate) fn find_key(&self, key: u64) -> Option<u32> {
        self.index().get(&key).copied()
    }

    /// One plus the largest batch index (0 for an empty set).
    pub fn batch_size(&self) -> usize {
        self.coords.iter().map(|c| c.batch as usize + 1).max().unwrap_or(0)
    }

    /// The coarser set of a strided (kernel 2, stride 2) convolution: every `floor(c / 2)` of
    /// an active site, once, in order of first appearance.
    pub fn downsample(&self) -> CoordSet {
        let mut seen = FxHashMap::with_capacity_and_hasher(self.len() / 4 + 1, Default::default());
        let mut coords = Vec::with_capacity(self.len() / 4 + 1);
        for &c in &self.coords {
            let p = c.parent();
            seen.entry(p.key_unchecked()).or_insert_with(|| {
                coords.push(p);
                (coords.len() - 1) as u32
            });
        }
        CoordSet { coords, index: OnceLock::from(seen), stride: self.stride * 2, id: NEXT_ID.fetch_add(1, Ordering::Relaxed) }
    }

    /// The finer set of SG-NN's generative upsampling: the 8 children of every site, child `o`
    /// of row `r` at row `8r + o` (see [`Coord::child`]). Fails if a child leaves the range.
    /// Children of distinct sites are distinct, so no index is needed to check them; it is built
    /// on the first lookup, if any (the convolution after an expansion reads the parents' map).
    pub fn children(&self) -> Result<CoordSet, CoordError> {
        let coords: Vec<Coord> = self.coords.iter().flat_map(|&c| (0..8).map(move |o| c.child(o))).collect();
        if coords.len() > u32::MAX as usize - 1 {
            return Err(CoordError::TooMany(coords.len()));
        }
        for c in &coords {
            c.key()?;
        }
        Ok(CoordSet {
            coords,
            index: OnceLock::new(),
            stride: (self.stride / 2).max(1),
            id: NEXT_ID.fetch_add(1, Ordering::Relaxed),
        })
    }

    /// The subset at `rows` (in that order), e.g. the sites kept by pruning. Its index is built
    /// on the first lookup, if any.
    pub fn select(&self, rows: &[u32]) -> CoordSet {
        let coords: Vec<Coord> = rows.iter().map(|&r| self.coords[r as usize]).collect();
        CoordSet { coords, index: OnceLock::new(), stride: self.stride, id: NEXT_ID.fetch_add(1, Ordering::Relaxed) }
    }

    /// The rows whose `mask` entry is true, for [`CoordSet::select`].
    pub fn rows_where(mask: impl IntoIterator<Item = bool>) -> Vec<u32> {
        mask.into_iter().enumerate().filter(|(_, m)| *m).map(|(i, _)| i as u32).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sorted_set_finds_every_site_as_an_indexed_one_does_and_unsorted_input_is_refused() {
        let coords: Vec<Coord> = (0..200).map(|i| Coord::new(0, i / 50, (i / 7) % 7, i % 7)).collect();
        let mut sorted = coords.clone();
        sorted.sort_unstable();
        sorted.dedup();
        let lazy = CoordSet::from_sorted(sorted.clone(), 1).expect("in range").expect("sorted");
        let eager = CoordSet::new(sorted.clone(), 1).expect("distinct");
        for (row, &c) in sorted.iter().enumerate() {
            assert_eq!(lazy.find_sorted(c), Some(row as u32));
            assert_eq!(lazy.find(c), eager.find(c), "{c:?}");
        }
        assert_eq!(lazy.find(Coord::new(0, 99, 0, 0)), None);
        assert_eq!(lazy.find_sorted(Coord::new(0, 99, 0, 0)), None);
        let mut twice = sorted.clone();
        twice.push(*sorted.last().expect("sites"));
        assert!(CoordSet::from_sorted(twice, 1).expect("in range").is_none(), "a duplicate is not strictly increasing");
        let mut reversed = sorted;
        reversed.reverse();
        assert!(CoordSet::from_sorted(reversed, 1).expect("in range").is_none());
    }
}
