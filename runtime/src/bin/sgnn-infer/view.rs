//! `sgnn-infer view`: one self-contained HTML page that shows a GLB in a browser, offline: the
//! GLB and a pinned three.js (vendored from npm into `runtime/assets/three/`, see
//! `scripts/vendor_three.sh`) embedded as base64 `data:` modules behind an import map, and our
//! viewer (`runtime/assets/viewer/`: orbit controls, surface / observed-completed / confidence
//! colouring from the mesh's `COLOR_0`, `_OBSERVED` and `_CONFIDENCE` attributes).

use std::path::Path;

use anyhow::{Context, bail, ensure};
use base64::Engine;

use crate::args::ViewArgs;
use crate::report::{check_output, print_rows};

/// The three.js release embedded in every page (`runtime/assets/three/VERSION`).
pub const THREE_VERSION: &str = include_str!("../../../assets/three/VERSION");

/// The largest GLB a page embeds (base64 makes it a third larger in the page).
const MAX_GLB_BYTES: u64 = 512 << 20;

/// One module of the page: its import-map name, its source, and the relative imports rewritten
/// to import-map names (a `data:` module has no base URL to resolve them against).
type Module = (&'static str, &'static str, &'static [(&'static str, &'static str)]);

/// The modules of the page.
const MODULES: [Module; 6] = [
    ("three-core", include_str!("../../../assets/three/three.core.min.js"), &[]),
    ("three", include_str!("../../../assets/three/three.module.min.js"), &[("\"./three.core.min.js\"", "\"three-core\"")]),
    (
        "three/addons/loaders/GLTFLoader.js",
        include_str!("../../../assets/three/GLTFLoader.js"),
        &[("'../utils/BufferGeometryUtils.js'", "'three/addons/utils/BufferGeometryUtils.js'")],
    ),
    ("three/addons/controls/OrbitControls.js", include_str!("../../../assets/three/OrbitControls.js"), &[]),
    ("three/addons/utils/BufferGeometryUtils.js", include_str!("../../../assets/three/BufferGeometryUtils.js"), &[]),
    ("three/addons/libs/meshopt_decoder.module.js", include_str!("../../../assets/three/meshopt_decoder.module.js"), &[]),
];

const TEMPLATE: &str = include_str!("../../../assets/viewer/viewer.html");
const VIEWER_JS: &str = include_str!("../../../assets/viewer/viewer.js");

pub fn run(a: ViewArgs, quiet: bool) -> anyhow::Result<()> {
    check_output(&a.output, &["html"])?;
    let glb = read_glb(&a.input)?;
    let title =
        a.title.clone().unwrap_or_else(|| a.input.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default());
    let page = page(&glb, &title)?;
    sgnn_runtime::atomic_write_bytes(&a.output, page.as_bytes())
        .with_context(|| format!("{}: cannot write", a.output.display()))?;
    let rows = vec![
        ("input", format!("{} ({} bytes)", a.input.display(), glb.len())),
        ("viewer", format!("three.js {} embedded; opens offline in any browser with WebGL", THREE_VERSION.trim())),
        ("output", format!("{} ({} bytes)", a.output.display(), page.len())),
    ];
    print_rows(quiet, "view", &rows);
    Ok(())
}

/// Reads `path` and checks it is a binary glTF 2.0 file whose header length matches.
fn read_glb(path: &Path) -> anyhow::Result<Vec<u8>> {
    let meta = std::fs::metadata(path).with_context(|| format!("{}: cannot read", path.display()))?;
    ensure!(meta.is_file(), "{}: not a file", path.display());
    ensure!(
        meta.len() <= MAX_GLB_BYTES,
        "{}: {} bytes, more than the {} MiB a viewer page embeds (simplify it: mesh --max-triangles, --compress meshopt)",
        path.display(),
        meta.len(),
        MAX_GLB_BYTES >> 20
    );
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    if bytes.len() < 20 || &bytes[0..4] != b"glTF" {
        bail!("{}: not a GLB file (binary glTF starts with the magic `glTF`)", path.display());
    }
    let word = |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    ensure!(word(4) == 2, "{}: glTF container version {}, expected 2", path.display(), word(4));
    ensure!(
        word(8) as usize == bytes.len(),
        "{}: the GLB header says {} bytes but the file has {} (truncated or padded)",
        path.display(),
        word(8),
        bytes.len()
    );
    Ok(bytes)
}

fn escape_html(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The page for `glb`.
fn page(glb: &[u8], title: &str) -> anyhow::Result<String> {
    let b64 = base64::engine::general_purpose::STANDARD;
    let mut imports = serde_json::Map::new();
    for (name, source, rewrites) in MODULES {
        let mut text = source.to_string();
        for (from, to) in rewrites {
            ensure!(
                text.contains(from),
                "the embedded {name} no longer imports {from}: update view.rs with the vendored three.js"
            );
            text = text.replace(from, to);
        }
        imports.insert(name.into(), format!("data:text/javascript;base64,{}", b64.encode(text)).into());
    }
    let map = serde_json::json!({ "imports": imports }).to_string();
    ensure!(!VIEWER_JS.contains("</script"), "the viewer script must not close its own element");
    Ok(TEMPLATE
        .replace("{{TITLE}}", &escape_html(title))
        .replace("{{GENERATOR}}", &format!("sgnn-infer {} (three.js {})", env!("CARGO_PKG_VERSION"), THREE_VERSION.trim()))
        .replace("{{IMPORTMAP}}", &map)
        .replace("{{GLB_BASE64}}", &b64.encode(glb))
        .replace("{{VIEWER_JS}}", VIEWER_JS))
}
