//! `gait play` in a real browser: Debian's Chromium, headless, driven by
//! playwright-core (`crates/gait-viewer/web/test/browser.mjs`): the robot is
//! drawn, W raises the commanded vx, J starts a jump, P pushes, malformed
//! messages are rejected while the page keeps working; on terrain
//! (`--terrain stairs_up:0.6`) the field is drawn, the scan shows and hides
//! with G, and W drives the robot.
//!
//! Skips when Chromium is missing, unless `GAIT_REQUIRE_BROWSER` is set
//! (CI installs Chromium and sets it).

use std::path::Path;
use std::process::Command;

#[test]
fn the_page_drives_the_robot_in_chromium() {
    let chromium = std::env::var("GAIT_CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into());
    if !Path::new(&chromium).exists() {
        assert!(
            std::env::var_os("GAIT_REQUIRE_BROWSER").is_none(),
            "GAIT_REQUIRE_BROWSER is set but {chromium} does not exist"
        );
        eprintln!("skipped: no Chromium at {chromium} (apt install chromium)");
        return;
    }
    let web = Path::new(env!("CARGO_MANIFEST_DIR")).join("../gait-viewer/web");
    let shot = std::env::temp_dir().join(format!("gait-play-{}.png", std::process::id()));
    let out = Command::new("node")
        .arg("test/browser.mjs")
        .arg(env!("CARGO_BIN_EXE_gait"))
        .arg(&shot)
        .current_dir(&web)
        .output()
        .expect("node runs (the viewer's build needed it too)");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!("{stdout}");
    assert!(
        out.status.success(),
        "browser test failed:\n{stdout}\n{stderr}"
    );
    for line in [
        "ok: the canvas is not blank",
        "ok: the robot shows",
        "ok: holding W raised the commanded vx",
        "ok: J started a jump",
        "ok: the server rejected 4 malformed messages",
        "ok: the terrain mesh has a vertex per sample",
        "ok: every scan point is on the platform",
        "ok: G hides the scan",
        "ok: the scan points show",
        "ok: W drives the robot on the stairs",
    ] {
        assert!(stdout.contains(line), "missing {line:?} in\n{stdout}");
    }
    assert!(std::fs::metadata(&shot).unwrap().len() > 10_000);
    let _ = std::fs::remove_file(shot);
}
