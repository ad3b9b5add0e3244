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
    /// Bytes of the maps cached now.
    pub bytes: usize,
    /// The most bytes cached at once.
    pub peak_bytes: usize,
    /// Bytes of every map built (the peak if none were ever dropped).
    pub built_bytes: usize,
}

impl CacheStats {
    /// Adds the figures of a cache used after this one (chunks, scene parts): counts and bytes
    /// built add up, the peak is the larger one.
    pub fn then(&mut self, later: &CacheStats) {
        self.hits += later.hits;
        self.builds += later.builds;
        self.build_seconds += later.build_seconds;
        self.built_bytes += later.built_bytes;
        self.peak_bytes = self.peak_bytes.max(later.peak_bytes);
        self.bytes = later.bytes;
    }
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
        let stats = &mut guard.1;
        stats.builds += 1;
        stats.build_seconds += map.build_seconds();
        if !guard.0.contains_key(&key) {
            let stats = &mut guard.1;
            stats.bytes += map.heap_bytes();
            stats.built_bytes += map.heap_bytes();
            stats.peak_bytes = stats.peak_bytes.max(stats.bytes);
        }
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

    /// Drops the submanifold map of `set`, if cached (e.g. after its last use).
    pub fn forget_submanifold(&self, set: &CoordSet, kernel: u32) {
        self.forget(MapKey { input: set.id(), output: set.id(), kind: MapKind::Submanifold { kernel } });
    }

    /// Drops the strided map from `fine` to `coarse`, if cached.
    pub fn forget_down(&self, fine: &CoordSet, coarse: &CoordSet) {
        self.forget(MapKey { input: fine.id(), output: coarse.id(), kind: MapKind::Down });
    }

    fn forget(&self, key: MapKey) {
        let mut guard = self.maps.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(m) = guard.0.remove(&key) {
            guard.1.bytes -= m.heap_bytes();
        }
    }

    /// Drops every map (e.g. between scenes).
    pub fn clear(&mut self) {
        let mut guard = self.maps.lock().unwrap_or_else(|e| e.into_inner());
        guard.0.clear();
        guard.1.bytes = 0;
    }
}
