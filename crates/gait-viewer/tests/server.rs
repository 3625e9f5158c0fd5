//! `gait play`'s server over a real WebSocket: the model and frames out,
//! commands in (clamped), malformed input dropped and counted while the
//! connection goes on, several tabs at once, a tab closing never stopping
//! the simulation.

use std::net::TcpStream;
use std::time::{Duration, Instant};

use gait_viewer::{play_config, Server, Session, Source};
use serde_json::Value;
use tungstenite::{Message, WebSocket};

fn start() -> Server {
    let model = gait_model::builtin::go2();
    let cfg = play_config(gait_env::EnvConfig::preset("seed").unwrap(), 1);
    let session = Session::new(model, cfg, None).unwrap();
    let source = Source::Live {
        session: Box::new(session),
        record: None,
    };
    Server::start(source, "127.0.0.1:0".parse().unwrap()).unwrap()
}

fn connect(server: &Server) -> WebSocket<TcpStream> {
    let stream = TcpStream::connect(server.addr()).unwrap();
    stream.set_nodelay(true).unwrap();
    let url = format!("ws://{}/ws", server.addr());
    let (ws, _) = tungstenite::client(url.as_str(), stream).unwrap();
    ws.get_ref()
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    ws
}

fn next(ws: &mut WebSocket<TcpStream>) -> Value {
    loop {
        match ws.read().unwrap() {
            Message::Text(t) => return serde_json::from_str(&t).unwrap(),
            _ => continue,
        }
    }
}

/// Reads until a frame satisfies `ok`, for at most `secs`; returns it.
fn frame_until(ws: &mut WebSocket<TcpStream>, secs: f64, ok: impl Fn(&Value) -> bool) -> Value {
    let start = Instant::now();
    loop {
        let msg = next(ws);
        if msg["type"] == "frame" && ok(&msg) {
            return msg;
        }
        assert!(
            start.elapsed().as_secs_f64() < secs,
            "no frame as expected within {secs} s; last: {msg}"
        );
    }
}

fn send(ws: &mut WebSocket<TcpStream>, text: &str) {
    ws.send(Message::text(text.to_string())).unwrap();
}

#[test]
fn commands_in_poses_out_malformed_input_dropped() {
    let server = start();
    let mut a = connect(&server);
    let model = next(&mut a);
    assert_eq!(model["type"], "model");
    let bodies = model["bodies"].as_array().unwrap();
    assert_eq!(bodies.len(), 13, "the Go2's base and 12 leg bodies");
    assert!(bodies
        .iter()
        .any(|b| !b["collisions"].as_array().unwrap().is_empty()));

    // The robot stands under PD: after a second its base rests at about the standing height.
    let f = frame_until(&mut a, 5.0, |f| f["t"].as_f64().unwrap() > 1.0);
    let base = &f["envs"][0]["bodies"][0];
    let z = base[2].as_f64().unwrap();
    assert!((0.2..0.4).contains(&z), "base height {z}: {f}");
    assert_eq!(
        f["envs"][0]["contacts"],
        serde_json::json!([true, true, true, true])
    );

    send(&mut a, r#"{"type":"command","vx":0.5,"vy":-0.2,"wz":0.3}"#);
    frame_until(&mut a, 2.0, |f| f["envs"][0]["command"][0] == 0.5);
    // Out of range: clamped to the task's range (vx ≤ 2, ωz ≥ −1.5, height ≤ 0.34).
    send(
        &mut a,
        r#"{"type":"command","vx":99,"vy":0,"wz":-7,"height":3}"#,
    );
    let f = frame_until(&mut a, 2.0, |f| f["envs"][0]["command"][0] == 2.0);
    assert_eq!(
        f["envs"][0]["command"],
        serde_json::json!([2.0, 0.0, -1.5, 0.34])
    );

    // Malformed, unknown, out of range and oversized messages: each rejected and counted.
    let oversized = format!(r#"{{"type":"reset","x":"{}"}}"#, "x".repeat(6000));
    for bad in [
        "garbage",
        r#"{"type":"fly"}"#,
        r#"{"type":"command","vx":"fast","vy":0,"wz":0}"#,
        r#"{"type":"jump","env":5}"#,
        oversized.as_str(),
    ] {
        send(&mut a, bad);
    }
    a.send(Message::binary(vec![1u8, 2, 3])).unwrap();
    let mut rejected = 0;
    let start = Instant::now();
    while rejected < 5 {
        let msg = next(&mut a);
        if msg["type"] == "rejected" {
            rejected += 1;
        }
        assert!(start.elapsed().as_secs() < 5, "rejections did not arrive");
    }
    let f = frame_until(&mut a, 2.0, |f| f["dropped"] == 6);
    assert_eq!(server.dropped(), 6);
    assert_eq!(
        f["envs"][0]["command"][0], 2.0,
        "the session kept its command"
    );

    // The connection still works: a push moves the robot sideways.
    send(&mut a, r#"{"type":"command","vx":0,"vy":0,"wz":0}"#);
    send(&mut a, r#"{"type":"push","dv":[0,1.5]}"#);
    frame_until(&mut a, 2.0, |f| {
        f["envs"][0]["actual"][1].as_f64().unwrap().abs() > 0.5
    });
    send(&mut a, r#"{"type":"jump"}"#);
    frame_until(&mut a, 2.0, |f| f["envs"][0]["jump"] != "idle");

    // A second tab; the first closes; the simulation goes on for the second.
    let mut b = connect(&server);
    assert_eq!(next(&mut b)["type"], "model");
    let t0 = frame_until(&mut b, 2.0, |_| true)["t"].as_f64().unwrap();
    a.close(None).unwrap();
    drop(a);
    let f = frame_until(&mut b, 3.0, |f| f["t"].as_f64().unwrap() > t0 + 0.5);
    assert_eq!(f["clients"], 1, "{f}");
}

#[test]
fn the_page_and_its_script_are_served_and_other_paths_are_not() {
    use std::io::{Read, Write};
    let server = start();
    let get = |path: &str| {
        let mut s = TcpStream::connect(server.addr()).unwrap();
        write!(s, "GET {path} HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
        let mut out = Vec::new();
        s.read_to_end(&mut out).unwrap();
        String::from_utf8_lossy(&out).into_owned()
    };
    let page = get("/");
    assert!(
        page.starts_with("HTTP/1.1 200") && page.contains("/app.js"),
        "{page}"
    );
    let script = get("/app.js");
    assert!(script.starts_with("HTTP/1.1 200") && script.contains("WebGLRenderer"));
    assert!(get("/../../etc/passwd").starts_with("HTTP/1.1 404"));
    assert!(
        get("/mesh/0.dae").starts_with("HTTP/1.1 404"),
        "the built-in Go2 has no meshes"
    );
}

#[test]
fn dragging_the_body_up_lifts_it() {
    let server = start();
    let mut ws = connect(&server);
    next(&mut ws);
    let f = frame_until(&mut ws, 5.0, |f| f["t"].as_f64().unwrap() > 0.8);
    let z0 = f["envs"][0]["bodies"][0][2].as_f64().unwrap();
    // A spring from the base's origin to half a metre above it.
    let target = format!(
        r#"{{"type":"drag","body":0,"point":[0,0,0],"target":[0,0,{}]}}"#,
        z0 + 0.5
    );
    send(&mut ws, &target);
    let f = frame_until(&mut ws, 3.0, |f| {
        f["envs"][0]["bodies"][0][2].as_f64().unwrap() > z0 + 0.1
    });
    assert_eq!(f["envs"][0]["dragged"], true);
    send(&mut ws, r#"{"type":"release"}"#);
    frame_until(&mut ws, 3.0, |f| f["envs"][0]["dragged"] == false);
}

#[test]
fn a_recorded_session_replays() {
    let path = std::env::temp_dir().join(format!("gait-record-{}.jsonl", std::process::id()));
    let model = gait_model::builtin::go2();
    let cfg = play_config(gait_env::EnvConfig::preset("seed").unwrap(), 1);
    let session = Session::new(model, cfg, None).unwrap();
    let source = Source::Live {
        session: Box::new(session),
        record: Some(gait_viewer::Recorder::create(&path).unwrap()),
    };
    let mut server = Server::start(source, "127.0.0.1:0".parse().unwrap()).unwrap();
    std::thread::sleep(Duration::from_millis(600));
    server.stop();
    let replay = gait_viewer::Replay::open(&path).unwrap();
    assert!(replay.frames.len() >= 10, "{} frames", replay.frames.len());
    assert!(replay.model.contains("\"type\":\"model\""));

    let server = Server::start(Source::Replay(replay), "127.0.0.1:0".parse().unwrap()).unwrap();
    let mut ws = connect(&server);
    assert_eq!(next(&mut ws)["type"], "model");
    let f = frame_until(&mut ws, 3.0, |_| true);
    assert_eq!(f["replay"], true);
    assert_eq!(f["envs"][0]["bodies"].as_array().unwrap().len(), 13);

    // Not a recording: refused with the file and line named.
    std::fs::write(&path, "{\"type\":\"frame\"}\n").unwrap();
    let err = gait_viewer::Replay::open(&path).err().unwrap().to_string();
    assert!(
        err.contains("line 1") && err.contains("gait-record"),
        "{err}"
    );
    std::fs::remove_file(&path).unwrap();
}
