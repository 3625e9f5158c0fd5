//! The server of `gait play`: one thread runs the simulation in real time
//! and publishes each frame; each connection gets its own thread, which
//! serves the page (plain HTTP on `/`, `/app.js`, `/mesh/{i}.{ext}`) or,
//! on `/ws`, a WebSocket that sends the model, then the latest frame as it
//! comes, and passes checked messages back to the simulation. Every socket
//! has TCP_NODELAY (without it each small frame waits ~40 ms for an ACK).
//! A slow or closed tab never holds the simulation up: frames are
//! published, not queued, and a tab that falls behind skips to the latest.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Message, WebSocket};

use crate::protocol::{self, ClientMessage};
use crate::record::{Recorder, Replay};
use crate::session::Session;

const INDEX_HTML: &str = include_str!("../web/index.html");
const APP_JS: &str = include_str!(concat!(env!("OUT_DIR"), "/app.js"));

/// The latest frame, with a sequence number tabs wait on.
struct Latest {
    seq: u64,
    frame: Arc<str>,
}

/// What the simulation thread and the connection threads share.
struct Shared {
    model: String,
    meshes: Vec<PathBuf>,
    envs: usize,
    bodies: usize,
    latest: Mutex<Latest>,
    fresh: Condvar,
    commands: Mutex<Sender<ClientMessage>>,
    dropped: AtomicU64,
    accepted: AtomicU64,
    clients: AtomicUsize,
    stop: AtomicBool,
}

/// Where the frames come from.
pub enum Source {
    Live {
        session: Box<Session>,
        record: Option<Recorder>,
    },
    Replay(Replay),
}

/// A running server; dropping it (or [`Server::stop`]) stops it.
pub struct Server {
    addr: SocketAddr,
    shared: Arc<Shared>,
    sim: Option<std::thread::JoinHandle<()>>,
}

impl Server {
    /// Binds `addr` (port 0: any free port) and starts the simulation.
    pub fn start(source: Source, addr: SocketAddr) -> std::io::Result<Server> {
        let listener = TcpListener::bind(addr)?;
        let addr = listener.local_addr()?;
        let (model, meshes, envs, bodies) = match &source {
            Source::Live { session, .. } => {
                let meshes = session.mesh_files();
                let model = session.model_message(&meshes).to_string();
                (model, meshes, session.envs(), session.bodies())
            }
            Source::Replay(r) => (r.model.clone(), Vec::new(), 1, 0),
        };
        let (tx, rx) = channel();
        let shared = Arc::new(Shared {
            model,
            meshes,
            envs,
            bodies,
            latest: Mutex::new(Latest {
                seq: 0,
                frame: Arc::from("{}"),
            }),
            fresh: Condvar::new(),
            commands: Mutex::new(tx),
            dropped: AtomicU64::new(0),
            accepted: AtomicU64::new(0),
            clients: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
        });
        let sim = {
            let shared = shared.clone();
            std::thread::Builder::new()
                .name("gait-play-sim".into())
                .spawn(move || simulate(source, rx, &shared))?
        };
        {
            let shared = shared.clone();
            std::thread::Builder::new()
                .name("gait-play-accept".into())
                .spawn(move || {
                    for stream in listener.incoming() {
                        if shared.stop.load(Ordering::Relaxed) {
                            break;
                        }
                        let Ok(stream) = stream else { continue };
                        let shared = shared.clone();
                        let _ = std::thread::Builder::new()
                            .name("gait-play-conn".into())
                            .spawn(move || {
                                if let Err(e) = connection(stream, &shared) {
                                    tracing::debug!("connection ended: {e}");
                                }
                            });
                    }
                })?;
        }
        Ok(Server {
            addr,
            shared,
            sim: Some(sim),
        })
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Messages dropped as malformed, oversized or out of range.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// Stops the simulation (and a recording, flushed) and waits for it.
    pub fn stop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        self.shared.fresh.notify_all();
        // Wake the accept loop.
        let _ = TcpStream::connect(self.addr);
        if let Some(sim) = self.sim.take() {
            let _ = sim.join();
        }
    }

    /// Runs until `stop` is set (Ctrl-C), then stops.
    pub fn run_until(mut self, stop: &AtomicBool) {
        while !stop.load(Ordering::Relaxed) && !self.sim.as_ref().is_some_and(|s| s.is_finished()) {
            std::thread::sleep(Duration::from_millis(50));
        }
        self.stop();
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop();
    }
}

fn publish(shared: &Shared, frame: String) {
    let mut latest = shared.latest.lock().unwrap();
    latest.seq += 1;
    latest.frame = Arc::from(frame);
    drop(latest);
    shared.fresh.notify_all();
}

/// Adds the server's own counters to a frame.
fn stamp(frame: &mut serde_json::Value, shared: &Shared, rtf: f64, steps_per_s: f64) {
    frame["rtf"] = serde_json::json!((rtf * 1000.0).round() / 1000.0);
    frame["steps_per_s"] = serde_json::json!(steps_per_s.round());
    frame["dropped"] = serde_json::json!(shared.dropped.load(Ordering::Relaxed));
    frame["accepted"] = serde_json::json!(shared.accepted.load(Ordering::Relaxed));
    frame["clients"] = serde_json::json!(shared.clients.load(Ordering::Relaxed));
}

/// The simulation thread: real time, one policy step per `dt`.
fn simulate(source: Source, commands: Receiver<ClientMessage>, shared: &Shared) {
    match source {
        Source::Live {
            mut session,
            mut record,
        } => {
            let dt = Duration::from_secs_f64(session.dt());
            let start = Instant::now();
            let mut next = start;
            let (mut window_start, mut window_steps, mut window_sim) = (Instant::now(), 0u32, 0.0);
            let (mut rtf, mut rate) = (0.0, 0.0);
            if let Some(r) = &mut record {
                r.model(&shared.model);
            }
            while !shared.stop.load(Ordering::Relaxed) {
                while let Ok(msg) = commands.try_recv() {
                    session.apply(msg);
                }
                let before = session.time();
                if let Err(e) = session.step() {
                    tracing::error!("simulation step failed: {e}");
                    break;
                }
                window_steps += 1;
                window_sim += session.time() - before;
                let elapsed = window_start.elapsed().as_secs_f64();
                if elapsed >= 0.5 {
                    rtf = window_sim / elapsed;
                    rate = window_steps as f64 / elapsed;
                    (window_start, window_steps, window_sim) = (Instant::now(), 0, 0.0);
                }
                let mut frame = session.frame();
                stamp(&mut frame, shared, rtf, rate);
                let text = frame.to_string();
                if let Some(r) = &mut record {
                    if !session.paused() {
                        r.frame(&text);
                    }
                }
                publish(shared, text);
                next += dt;
                let now = Instant::now();
                if next > now {
                    std::thread::sleep(next - now);
                } else if now - next > Duration::from_millis(200) {
                    // Fell behind (a slow machine): do not try to catch up.
                    next = now;
                }
            }
            if let Some(r) = record {
                r.finish();
            }
        }
        Source::Replay(replay) => {
            let mut paused = false;
            let mut k = 0usize;
            let dt = replay.dt;
            while !shared.stop.load(Ordering::Relaxed) {
                while let Ok(msg) = commands.try_recv() {
                    match msg {
                        ClientMessage::Pause { paused: p } => paused = p,
                        ClientMessage::Reset => k = 0,
                        _ => {}
                    }
                }
                if replay.frames.is_empty() {
                    break;
                }
                if !paused {
                    k = (k + 1) % replay.frames.len();
                }
                let mut frame: serde_json::Value =
                    serde_json::from_str(&replay.frames[k]).unwrap_or_default();
                frame["replay"] = serde_json::json!(true);
                frame["paused"] = serde_json::json!(paused);
                stamp(&mut frame, shared, if paused { 0.0 } else { 1.0 }, 1.0 / dt);
                publish(shared, frame.to_string());
                std::thread::sleep(Duration::from_secs_f64(dt));
            }
        }
    }
}

/// Reads the request head without consuming it (the WebSocket handshake
/// reads it again).
fn peek_head(stream: &TcpStream) -> std::io::Result<String> {
    let mut buf = [0u8; 8192];
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let n = stream.peek(&mut buf)?;
        let head = String::from_utf8_lossy(&buf[..n]).into_owned();
        if head.contains("\r\n\r\n") || n == buf.len() {
            return Ok(head);
        }
        if n == 0 || Instant::now() > deadline {
            return Err(std::io::Error::other("incomplete request"));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn connection(mut stream: TcpStream, shared: &Shared) -> std::io::Result<()> {
    stream.set_nodelay(true)?;
    let head = peek_head(&stream)?;
    let request_line = head.lines().next().unwrap_or_default().to_string();
    let mut parts = request_line.split_whitespace();
    let (method, target) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
    let path = target.split('?').next().unwrap_or("");
    let upgrade = head.to_ascii_lowercase().contains("upgrade: websocket");
    if path == "/ws" && upgrade {
        return websocket(stream, shared);
    }
    // Consume the head we peeked.
    let mut sink = vec![0u8; head.len().min(8192)];
    stream.read_exact(&mut sink)?;
    let (status, kind, body): (&str, &str, Vec<u8>) = match (method, path) {
        ("GET", "/") | ("GET", "/index.html") => (
            "200 OK",
            "text/html; charset=utf-8",
            INDEX_HTML.as_bytes().to_vec(),
        ),
        ("GET", "/app.js") => (
            "200 OK",
            "text/javascript; charset=utf-8",
            APP_JS.as_bytes().to_vec(),
        ),
        ("GET", p) if p.starts_with("/mesh/") => {
            let file = p["/mesh/".len()..]
                .split('.')
                .next()
                .and_then(|i| i.parse::<usize>().ok());
            match file.and_then(|i| shared.meshes.get(i)) {
                Some(path) => match std::fs::read(path) {
                    Ok(bytes) => ("200 OK", "application/octet-stream", bytes),
                    Err(_) => (
                        "404 Not Found",
                        "text/plain",
                        b"mesh file unreadable".to_vec(),
                    ),
                },
                None => ("404 Not Found", "text/plain", b"no such mesh".to_vec()),
            }
        }
        ("GET", _) => ("404 Not Found", "text/plain", b"not found".to_vec()),
        _ => ("405 Method Not Allowed", "text/plain", b"GET only".to_vec()),
    };
    let header = format!(
        "HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nCache-Control: no-cache\r\nConnection: close\r\n\r\n",
        body.len()
    );
    stream.write_all(header.as_bytes())?;
    stream.write_all(&body)?;
    stream.flush()
}

fn websocket(stream: TcpStream, shared: &Shared) -> std::io::Result<()> {
    let config = WebSocketConfig::default()
        .max_message_size(Some(1 << 20))
        .max_frame_size(Some(1 << 20));
    let mut ws: WebSocket<TcpStream> =
        tungstenite::accept_with_config(stream, Some(config)).map_err(std::io::Error::other)?;
    ws.get_mut()
        .set_read_timeout(Some(Duration::from_millis(5)))?;
    shared.clients.fetch_add(1, Ordering::Relaxed);
    let result = serve_socket(&mut ws, shared);
    shared.clients.fetch_sub(1, Ordering::Relaxed);
    let _ = ws.close(None);
    let _ = ws.flush();
    result
}

fn serve_socket(ws: &mut WebSocket<TcpStream>, shared: &Shared) -> std::io::Result<()> {
    let io = std::io::Error::other;
    ws.send(Message::text(shared.model.clone())).map_err(io)?;
    let commands = shared.commands.lock().unwrap().clone();
    let mut seen = 0u64;
    while !shared.stop.load(Ordering::Relaxed) {
        match ws.read() {
            Ok(Message::Text(text)) => match protocol::parse(&text, shared.envs, shared.bodies) {
                Ok(msg) => {
                    shared.accepted.fetch_add(1, Ordering::Relaxed);
                    let _ = commands.send(msg);
                }
                Err(why) => {
                    let n = shared.dropped.fetch_add(1, Ordering::Relaxed) + 1;
                    tracing::debug!("dropped a message ({why})");
                    let reply = serde_json::json!({"type": "rejected", "why": why, "dropped": n});
                    ws.send(Message::text(reply.to_string())).map_err(io)?;
                }
            },
            Ok(Message::Binary(_)) => {
                shared.dropped.fetch_add(1, Ordering::Relaxed);
            }
            Ok(Message::Close(_)) => return Ok(()),
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(tungstenite::Error::Capacity(_)) => {
                shared.dropped.fetch_add(1, Ordering::Relaxed);
                return Ok(());
            }
            Err(e) => return Err(io(e)),
        }
        // The newest frame, if there is one this tab has not had.
        let frame = {
            let latest = shared.latest.lock().unwrap();
            let latest = if latest.seq == seen {
                shared
                    .fresh
                    .wait_timeout(latest, Duration::from_millis(10))
                    .unwrap()
                    .0
            } else {
                latest
            };
            (latest.seq != seen).then(|| {
                seen = latest.seq;
                latest.frame.clone()
            })
        };
        if let Some(frame) = frame {
            ws.send(Message::text(frame.to_string())).map_err(io)?;
        }
    }
    Ok(())
}
