//! Kernel maps built once per coordinate set and reused by every layer of that level.

use std::sync::{Arc, Mutex};

use rustc_hash::FxHashMap;

use super::{CoordSet, KernelMap, MapKind};

/// The identity of a kernel map: input set, output set and kind (kernel, stride).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct MapKey {
    /// [`CoordSet::id`] of the input set.
    pub input: u64,
    /// [`CoordSet::id`] of the output set.
    pub output: u64,
    /// Kind of map.
    pub kind: MapKind,
}

/// Use counts and build time of a [`KernelMapCache`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CacheStats {
    /// Maps served from the cache.
    pub hits: usize,
    /// Maps built.
    pub builds: usize,
    /// Seconds spent building maps.
    pub build_seconds: f64,
}

/// A cache of kernel maps keyed by [`MapKey`] (thread-safe).
#[derive(Debug, Default)]
pub struct KernelMapCache {
    maps: Mutex<(FxHashMap<MapKey, Arc<KernelMap>>, CacheStats)>,
}

impl KernelMapCache {
    /// An empty cache.
    pub fn new() -> KernelMapCache {
        KernelMapCache::default()
    }

    fn get_or_build(&self, key: MapKey, build: impl FnOnce() -> Option<KernelMap>) -> Option<Arc<KernelMap>> {
        {
            let mut guard = self.maps.lock().unwrap_or_else(|e| e.into_inner());
            if let Some(m) = guard.0.get(&key).cloned() {
                guard.1.hits += 1;
                return Some(m);
            }
        }
        let map = Arc::new(build()?);
        let mut guard = self.maps.lock().unwrap_or_else(|e| e.into_inner());
        guard.1.builds += 1;
        guard.1.build_seconds += map.build_seconds();
        Some(guard.0.entry(key).or_insert(map).clone())
    }

    /// The submanifold map of `set` (see [`KernelMap::submanifold`]).
    pub fn submanifold(&self, set: &CoordSet, kernel: u32) -> Option<Arc<KernelMap>> {
        let key = MapKey { input: set.id(), output: set.id(), kind: MapKind::Submanifold { kernel } };
        self.get_or_build(key, || KernelMap::submanifold(set, kernel))
    }

    /// The strided map from `fine` to `coarse` (see [`KernelMap::down`]).
    pub fn down(&self, fine: &CoordSet, coarse: &CoordSet) -> Option<Arc<KernelMap>> {
        let key = MapKey { input: fine.id(), output: coarse.id(), kind: MapKind::Down };
        self.get_or_build(key, || KernelMap::down(fine, coarse))
    }

    /// Use counts and build time so far.
    pub fn stats(&self) -> CacheStats {
        self.maps.lock().unwrap_or_else(|e| e.into_inner()).1
    }

    /// Drops every map (e.g. between scenes).
    pub fn clear(&mut self) {
        let mut guard = self.maps.lock().unwrap_or_else(|e| e.into_inner());
        guard.0.clear();
    }
}
