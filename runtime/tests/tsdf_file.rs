//! The `.tsdf` format: exact round trip, and rejection of every kind of damage.

use sgnn_runtime::fusion::FusionParams;
use sgnn_runtime::geometry::Vec3;
use sgnn_runtime::scene::{AnalyticScene, Shape};
use sgnn_runtime::tsdf::{TSDF_MAGIC, decode_tsdf, encode_tsdf, read_tsdf, write_tsdf};

use crate::support::{Scratch, fuse_scene, orbit};

fn small_volume() -> sgnn_runtime::fusion::TsdfVolume {
    let centre = Vec3::new(0.0, 0.0, 0.0);
    let scene = AnalyticScene::new(vec![Shape::Sphere { centre, radius: 0.1 }]);
    let params = FusionParams::default();
    fuse_scene(&scene, &orbit(centre.to_array(), 0.6)[..8], params)
}

#[test]
fn round_trip_is_exact() {
    let volume = small_volume();
    let source = serde_json::json!({ "test": "round trip" });
    let bytes = encode_tsdf(&volume, source.clone());
    let back = decode_tsdf(&bytes).expect("decode");
    assert_eq!(back.source, source);
    assert_eq!(back.volume.stats(), volume.stats());
    assert_eq!(back.volume.observed_voxels(), volume.observed_voxels());
    assert_eq!(back.volume.grid(), volume.grid());
    for v in volume.observed_voxels() {
        assert_eq!(back.volume.get(v), volume.get(v), "voxel {v:?}");
    }
    // Deterministic encoding: encoding the decoded volume gives the same bytes.
    assert_eq!(encode_tsdf(&back.volume, source), bytes);
    let dir = Scratch::new("tsdf-roundtrip");
    let path = dir.path("v.tsdf");
    write_tsdf(&path, &volume, serde_json::Value::Null).expect("write");
    assert_eq!(dir.files(), vec!["v.tsdf".to_string()], "no temporary file left behind");
    let file = read_tsdf(&path).expect("read");
    assert_eq!(file.volume.observed_voxels(), volume.observed_voxels());
}

#[test]
fn damaged_files_are_rejected() {
    let bytes = encode_tsdf(&small_volume(), serde_json::Value::Null);
    assert_eq!(&bytes[..8], TSDF_MAGIC);
    let mut cases: Vec<(&str, Vec<u8>)> = vec![
        ("empty", Vec::new()),
        ("magic only", bytes[..8].to_vec()),
        ("truncated header", bytes[..40].to_vec()),
        ("truncated data", bytes[..bytes.len() / 2].to_vec()),
        ("missing checksum", bytes[..bytes.len() - 8].to_vec()),
        ("trailing bytes", [bytes.clone(), vec![0u8; 3]].concat()),
    ];
    let mut flip = |name: &'static str, at: usize| {
        let mut b = bytes.clone();
        b[at] ^= 0x40;
        cases.push((name, b));
    };
    flip("bad magic", 0);
    flip("bad version", 8);
    flip("bad header length", 12);
    flip("flipped data byte", bytes.len() - 100);
    flip("flipped checksum", bytes.len() - 1);
    for (name, b) in cases {
        let err = decode_tsdf(&b).err().unwrap_or_else(|| panic!("{name}: accepted"));
        assert!(!err.is_empty(), "{name}");
        eprintln!("{name}: {err}");
    }
    // Read from disk, the error names the file.
    let dir = Scratch::new("tsdf-damaged");
    let path = dir.path("broken.tsdf");
    std::fs::write(&path, &bytes[..bytes.len() / 3]).expect("write");
    let msg = read_tsdf(&path).expect_err("rejected").to_string();
    assert!(msg.contains("broken.tsdf"), "{msg}");
}

/// A header that passes the checksum but states values the data contradicts is rejected too.
#[test]
fn inconsistent_headers_are_rejected() {
    let bytes = encode_tsdf(&small_volume(), serde_json::Value::Null);
    let header_len = u32::from_le_bytes(bytes[12..16].try_into().expect("4 bytes")) as usize;
    let header: serde_json::Value = serde_json::from_slice(&bytes[16..16 + header_len]).expect("json header");
    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let edits: Vec<(&str, Edit)> = vec![
        ("voxel size 0", Box::new(|h| h["voxel_size_m"] = 0.0.into())),
        ("negative truncation", Box::new(|h| h["truncation_voxels"] = (-3.0).into())),
        ("wrong voxel count", Box::new(|h| h["voxels"] = (h["voxels"].as_u64().unwrap_or(0) + 1).into())),
        ("wrong block size", Box::new(|h| h["block_size"] = 16.into())),
        ("unknown unit", Box::new(|h| h["sdf_unit"] = "metre".into())),
        ("not a rotation", Box::new(|h| h["grid_to_world"][0][1] = 0.5.into())),
    ];
    for (name, edit) in edits {
        let mut h = header.clone();
        edit(&mut h);
        let text = serde_json::to_vec(&h).expect("json");
        let mut b = bytes[..12].to_vec();
        b.extend_from_slice(&(text.len() as u32).to_le_bytes());
        b.extend_from_slice(&text);
        b.extend_from_slice(&bytes[16 + header_len..bytes.len() - 8]);
        let sum = b.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &x| (h ^ x as u64).wrapping_mul(0x0000_0100_0000_01b3));
        b.extend_from_slice(&sum.to_le_bytes());
        let err = decode_tsdf(&b).err().unwrap_or_else(|| panic!("{name}: accepted"));
        eprintln!("{name}: {err}");
    }
}

/// A body that passes the checksum but lists one voxel twice is rejected, naming the voxel.
#[test]
fn a_voxel_listed_twice_is_rejected() {
    let bytes = encode_tsdf(&small_volume(), serde_json::Value::Null);
    let header_len = u32::from_le_bytes(bytes[12..16].try_into().expect("4 bytes")) as usize;
    let coords = 16 + header_len;
    let mut b = bytes[..bytes.len() - 8].to_vec();
    // The second voxel's coordinates copied over the first's.
    let second: Vec<u8> = b[coords + 12..coords + 24].to_vec();
    b[coords..coords + 12].copy_from_slice(&second);
    let sum = b.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &x| (h ^ x as u64).wrapping_mul(0x0000_0100_0000_01b3));
    b.extend_from_slice(&sum.to_le_bytes());
    let Err(err) = decode_tsdf(&b) else { panic!("a duplicate voxel was accepted") };
    assert!(err.contains("listed twice"), "{err}");
    assert!(decode_tsdf(&bytes).is_ok(), "the file before the edit reads");
}
