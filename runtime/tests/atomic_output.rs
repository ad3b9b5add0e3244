//! Outputs replace their destination whole or not at all: files through a fresh temporary
//! (never following a symlink), folders by an exchange that leaves no moment without one.

use sgnn_runtime::{atomic_write, atomic_write_bytes, replace_dir, temporary_dir, temporary_path};

use crate::support::Scratch;

fn names(dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).expect("read dir").map(|e| e.expect("entry").file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn a_file_is_replaced_whole_and_a_failed_write_leaves_it() {
    let s = Scratch::new("atomic-file");
    let out = s.path("out.bin");
    atomic_write_bytes(&out, b"first").expect("write");
    let failed = atomic_write(&out, |f| {
        use std::io::Write;
        f.write_all(b"partial").map_err(|e| e.to_string())?;
        Err::<(), String>("the writer failed".into())
    });
    assert!(failed.is_err());
    assert_eq!(std::fs::read(&out).expect("read"), b"first", "a failed write leaves the old file");
    assert_eq!(names(&s.0), ["out.bin"], "no temporary left behind");
    // Temporary names differ on every call.
    assert_ne!(temporary_path(&out), temporary_path(&out));
}

#[cfg(unix)]
#[test]
fn a_symlink_at_the_destination_is_replaced_not_followed() {
    let s = Scratch::new("atomic-symlink");
    let victim = s.path("victim.txt");
    std::fs::write(&victim, "keep me").expect("write");
    let out = s.path("out.txt");
    std::os::unix::fs::symlink(&victim, &out).expect("symlink");
    atomic_write_bytes(&out, b"new").expect("write");
    assert_eq!(std::fs::read_to_string(&victim).expect("read"), "keep me");
    assert!(std::fs::symlink_metadata(&out).expect("meta").file_type().is_file());
    assert_eq!(std::fs::read(&out).expect("read"), b"new");
}

#[test]
fn a_folder_is_swapped_in_whole() {
    let s = Scratch::new("atomic-dir");
    let dest = s.path("bundle");
    for (round, file) in [(0, "a.txt"), (1, "b.txt")] {
        let tmp = temporary_dir(&dest).expect("temporary folder");
        std::fs::write(tmp.join(file), format!("round {round}")).expect("write");
        std::fs::create_dir(tmp.join("sub")).expect("sub");
        std::fs::write(tmp.join("sub").join("x"), "x").expect("write");
        replace_dir(&tmp, &dest).expect("replace");
        assert_eq!(names(&dest), [file, "sub"], "round {round}: only the new folder's files");
        assert_eq!(std::fs::read_to_string(dest.join(file)).expect("read"), format!("round {round}"));
        assert_eq!(names(&s.0), ["bundle"], "round {round}: nothing left beside it");
    }
}
