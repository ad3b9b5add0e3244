//! `sgnn-infer view` in a real browser: the page for a completed mesh is served from 127.0.0.1
//! (and opened from its file) in headless Chromium (Debian's `chromium`, software WebGL through SwiftShader);
//! the page must report the vertex count the GLB holds (read here with the `gltf` crate), draw
//! the mesh (pixel coverage of a screenshot), and colour observed and completed parts apart.

use std::io::{Read, Write};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::support::{Scratch, run_infer, stderr};

/// Chromium, if installed: `Err(reason)` when it is not (a failure under
/// `SGNN_REQUIRE_BROWSER=1`, which the test command sets after installing it).
fn chromium() -> Result<PathBuf, String> {
    let path = std::env::var_os("SGNN_CHROMIUM").map(PathBuf::from).unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"));
    if path.is_file() {
        return Ok(path);
    }
    let why = format!("{} not found", path.display());
    assert!(
        !std::env::var("SGNN_REQUIRE_BROWSER").is_ok_and(|v| v == "1"),
        "headless Chromium required (SGNN_REQUIRE_BROWSER=1): {why}"
    );
    eprintln!("skipping the browser test: {why} (scripts/test.sh installs Debian's chromium)");
    Err(why)
}

/// Serves the files of `dir` over HTTP on 127.0.0.1 (module scripts do not load from
/// `file://`) until the process ends; returns the base URL.
fn serve(dir: &Path) -> String {
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind 127.0.0.1");
    let port = listener.local_addr().expect("address").port();
    let dir = dir.to_path_buf();
    std::thread::spawn(move || {
        for stream in listener.incoming().flatten() {
            let mut stream = stream;
            let mut request = [0u8; 4096];
            let n = stream.read(&mut request).unwrap_or(0);
            let line = String::from_utf8_lossy(&request[..n]).lines().next().unwrap_or_default().to_string();
            let name =
                line.split(' ').nth(1).unwrap_or("/").trim_start_matches('/').split(['#', '?']).next().unwrap_or("").to_string();
            let body = (!name.contains("..")).then(|| std::fs::read(dir.join(&name)).ok()).flatten();
            let response = match body {
                Some(b) => {
                    let mut r = format!(
                        "HTTP/1.0 200 OK\r\nContent-Type: text/html; charset=utf-8\r\nContent-Length: {}\r\n\r\n",
                        b.len()
                    )
                    .into_bytes();
                    r.extend(b);
                    r
                }
                None => b"HTTP/1.0 404 Not Found\r\nContent-Length: 0\r\n\r\n".to_vec(),
            };
            let _ = stream.write_all(&response);
        }
    });
    format!("http://127.0.0.1:{port}")
}

/// Runs headless Chromium on `url` with `mode` (`--dump-dom` or `--screenshot=PATH`); stdout.
fn browse(chromium: &Path, profile: &Path, mode: &str, url: &str) -> String {
    let out = Command::new("timeout")
        .arg("120")
        .arg(chromium)
        .args([
            "--headless=new",
            "--no-sandbox",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
            "--hide-scrollbars",
            "--window-size=800,600",
            "--virtual-time-budget=20000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(mode)
        .arg(url)
        .output()
        .expect("run chromium");
    assert!(out.status.success(), "chromium {mode} {url}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Pixel shares of a screenshot below the page's panel: (not background, orange, blue).
fn coverage(png_path: &Path) -> (f64, f64, f64) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(png_path).expect("screenshot")));
    let mut reader = decoder.read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size().expect("png size")];
    let info = reader.next_frame(&mut buf).expect("png frame");
    let channels = info.color_type.samples();
    let (mut drawn, mut orange, mut blue, mut n) = (0usize, 0usize, 0usize, 0usize);
    for y in 100..info.height as usize {
        for x in 0..info.width as usize {
            let i = (y * info.width as usize + x) * channels;
            let [r, g, b] = [buf[i], buf[i + 1], buf[i + 2]].map(i32::from);
            n += 1;
            if (r - 0x20).abs() + (g - 0x23).abs() + (b - 0x2a).abs() > 24 {
                drawn += 1;
                orange += usize::from(r > g + 30 && g > b + 20);
                blue += usize::from(b > r + 30);
            }
        }
    }
    let share = |k: usize| k as f64 / n.max(1) as f64;
    (share(drawn), share(orange), share(blue))
}

#[test]
fn the_viewer_page_draws_a_completed_mesh_in_headless_chromium() {
    let scratch = Scratch::new("viewer");
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/tiny");
    let (glb, html) = (scratch.path("done.glb"), scratch.path("done.html"));
    let s = |p: &Path| p.to_str().expect("utf-8 path").to_string();
    let input = s(&golden.join("input.tsdf"));
    let o = run_infer(&["complete", &input, "-m", &s(&golden.join("bundle")), "-o", &s(&glb), "--attributes"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run_infer(&["view", &s(&glb), "-o", &s(&html), "--title", "tiny <room>"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let page = std::fs::read_to_string(&html).expect("page");
    assert!(page.contains("tiny &lt;room&gt;") && !page.contains("{{"), "title escaped, every placeholder filled");
    assert!(!page.contains("http://") && !page.contains("https://cdn"), "nothing is fetched from the network");
    let doc = gltf::Gltf::from_slice(&std::fs::read(&glb).expect("glb")).expect("glb reads back");
    let vertices: usize = doc
        .meshes()
        .flat_map(|m| m.primitives().map(|p| p.get(&gltf::Semantic::Positions).map_or(0, |a| a.count())).collect::<Vec<_>>())
        .sum();
    assert!(vertices > 1000);

    // Bad input: not a GLB, a truncated GLB; named, and no page written.
    for (name, bytes) in
        [("text.glb", b"hello world, not a mesh".to_vec()), ("cut.glb", std::fs::read(&glb).expect("glb")[..100].to_vec())]
    {
        let p = scratch.path(name);
        std::fs::write(&p, bytes).expect("write");
        let out = scratch.path(&format!("{name}.html"));
        let o = run_infer(&["view", &s(&p), "-o", &s(&out)]);
        assert!(!o.status.success() && stderr(&o).contains(name) && !out.exists(), "{}", stderr(&o));
    }

    let Ok(chromium) = chromium() else { return };
    let base = serve(&scratch.0);
    let dom = browse(&chromium, &scratch.path("profile-dom"), "--dump-dom", &format!("{base}/done.html#colour=observed"));
    let status = format!("loaded {vertices} vertices");
    assert!(
        dom.contains(&status),
        "the page reports the GLB's {vertices} vertices: {}",
        dom.lines().filter(|l| l.contains("status")).collect::<String>()
    );
    assert!(dom.contains("colouring: observed"), "the URL picks the colouring");
    // Straight from the file too: the modules are data: URLs, nothing is fetched.
    let dom = browse(&chromium, &scratch.path("profile-file"), "--dump-dom", &format!("file://{}", html.display()));
    assert!(dom.contains(&status), "from file://: {}", dom.lines().filter(|l| l.contains("status")).collect::<String>());
    let shot = scratch.path("shot.png");
    browse(
        &chromium,
        &scratch.path("profile-shot"),
        &format!("--screenshot={}", shot.display()),
        &format!("{base}/done.html#colour=observed"),
    );
    let (drawn, orange, blue) = coverage(&shot);
    println!(
        "viewer screenshot: {:.1} % drawn, {:.1} % completed (orange), {:.1} % observed (blue)",
        100.0 * drawn,
        100.0 * orange,
        100.0 * blue
    );
    assert!(drawn > 0.15, "the mesh covers the view: {drawn:.3}");
    assert!(orange > 0.005 && blue > 0.05, "observed and completed parts coloured apart: orange {orange:.3}, blue {blue:.3}");
}
