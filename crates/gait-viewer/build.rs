//! Builds the page `gait play` serves: installs the pinned npm packages
//! (three.js, esbuild) from `web/package-lock.json` when they are missing
//! or stale, and bundles `web/src` into `$OUT_DIR/app.js`, which the crate
//! embeds. Needs Node.js and npm at build time only.

use std::path::Path;
use std::process::Command;

fn run(cmd: &mut Command, what: &str) {
    let status = cmd.status().unwrap_or_else(|e| {
        panic!(
            "gait-viewer: cannot run {what} ({e}).\n\
             Building the browser page needs Node.js (18 or newer) and npm:\n\
             Debian/Ubuntu: `sudo apt install nodejs npm`; macOS: `brew install node`; \
             or https://nodejs.org/"
        )
    });
    if !status.success() {
        panic!("gait-viewer: {what} failed ({status}); see its output above");
    }
}

fn main() {
    let web = Path::new(env!("CARGO_MANIFEST_DIR")).join("web");
    for path in ["src", "build.mjs", "package.json", "package-lock.json"] {
        println!("cargo:rerun-if-changed=web/{path}");
    }
    let out_dir = std::env::var("OUT_DIR").expect("cargo sets OUT_DIR");
    let lock = web.join("package-lock.json");
    let installed = web.join("node_modules/.package-lock.json");
    let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    let stale = match (modified(&installed), modified(&lock)) {
        (Some(i), Some(l)) => i < l,
        _ => true,
    };
    if stale {
        run(
            Command::new("npm")
                .args(["ci", "--no-audit", "--no-fund", "--loglevel=error"])
                .current_dir(&web),
            "`npm ci` in crates/gait-viewer/web",
        );
    }
    run(
        Command::new("node")
            .arg("build.mjs")
            .arg(&out_dir)
            .current_dir(&web),
        "`node build.mjs` (the page bundle)",
    );
}
