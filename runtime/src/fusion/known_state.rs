//! What fusion knows about a voxel: the mask SG-NN's self-supervision needs.

/// The observation state of a voxel, with the codes of SG-NN's `.knw` files
/// (`../shared/reference/sgnn-reference.md` §6): the training loss is masked where the
/// *target* is [`KnownState::Unobserved`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum KnownState {
    /// Seen as free space: signed distance > +1 voxel (including space carved far from surfaces).
    KnownEmpty = 0,
    /// Seen within 1 voxel of a surface: |signed distance| ≤ 1 voxel.
    NearSurface = 1,
    /// Never seen, or seen only as lying behind a surface (signed distance < −1 voxel).
    Unobserved = 2,
}

impl KnownState {
    /// Distance (voxels) within which an observed voxel counts as near the surface.
    pub const NEAR_SURFACE_VOXELS: f32 = 1.0;

    /// The state of a voxel observed with fused signed distance `sdf` (voxel units).
    pub fn from_sdf(sdf: f32) -> KnownState {
        if sdf > Self::NEAR_SURFACE_VOXELS {
            KnownState::KnownEmpty
        } else if sdf >= -Self::NEAR_SURFACE_VOXELS {
            KnownState::NearSurface
        } else {
            KnownState::Unobserved
        }
    }

    /// The state from its file code.
    pub fn from_code(code: u8) -> Option<KnownState> {
        match code {
            0 => Some(KnownState::KnownEmpty),
            1 => Some(KnownState::NearSurface),
            2 => Some(KnownState::Unobserved),
            _ => None,
        }
    }

    /// A short name for summaries.
    pub fn name(self) -> &'static str {
        match self {
            KnownState::KnownEmpty => "known empty",
            KnownState::NearSurface => "near surface",
            KnownState::Unobserved => "unobserved",
        }
    }
}
