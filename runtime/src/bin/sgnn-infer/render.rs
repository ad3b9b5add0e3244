//! `sgnn-infer render`: `.tsdf` files → one PNG with a column per file (top-down and oblique).

use anyhow::{Context, bail};
use sgnn_runtime::mesh::{View, marching_cubes, render_panels};
use sgnn_runtime::tsdf::read_tsdf;

use crate::args::RenderArgs;
use crate::report::{check_output, print_rows};

/// Column colours: grey-blue, sand, green, rose, then repeating.
const TINTS: [[u8; 3]; 4] = [[170, 190, 220], [225, 205, 160], [170, 215, 170], [230, 175, 180]];

pub fn run(a: RenderArgs, quiet: bool) -> anyhow::Result<()> {
    check_output(&a.output, &["png"])?;
    let size: Vec<usize> = a
        .size
        .split('x')
        .map(str::parse)
        .collect::<Result<_, _>>()
        .with_context(|| format!("--size {:?}: expected WIDTHxHEIGHT", a.size))?;
    let [w, h] = size[..] else { bail!("--size {:?}: expected WIDTHxHEIGHT", a.size) };
    if !(16..=4096).contains(&w) || !(16..=4096).contains(&h) {
        bail!("--size {}: each side must be 16..=4096 pixels", a.size);
    }
    let mut meshes = Vec::new();
    for p in &a.inputs {
        let file = read_tsdf(p)?;
        meshes.push(marching_cubes(&file.volume).with_context(|| p.display().to_string())?);
    }
    let refs: Vec<_> = meshes.iter().collect();
    let tints: Vec<[u8; 3]> = (0..refs.len()).map(|i| TINTS[i % TINTS.len()]).collect();
    let Some(img) = render_panels(&refs, &tints, &[View::TopDown, View::Oblique], (w, h)) else {
        bail!("no surface in any input: nothing to render");
    };
    let bytes = img.to_png().context("encoding the PNG")?;
    sgnn_runtime::atomic_write_bytes(&a.output, &bytes).with_context(|| a.output.display().to_string())?;
    let cols: Vec<String> =
        a.inputs.iter().zip(&meshes).map(|(p, m)| format!("{} ({} triangles)", p.display(), m.triangle_count())).collect();
    print_rows(
        quiet,
        "rendered",
        &[("columns", cols.join(", ")), ("output", format!("{} ({}×{})", a.output.display(), img.width, img.height))],
    );
    Ok(())
}
