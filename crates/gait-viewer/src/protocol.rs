//! What the page and the server say to each other over the WebSocket.
//!
//! Page → server: small JSON objects with a `type` (below). Each is checked
//! before it reaches the simulation: at most [`MAX_MESSAGE_BYTES`], known
//! type and fields only, finite numbers, indices in range; a message that
//! fails is dropped and counted, and the connection goes on. Commands are
//! clamped to the task's ranges by the session.
//!
//! Server → page: one `model` message on connecting (bodies, geometry,
//! command ranges), then a `frame` per policy step (poses, commanded and
//! actual velocities, jump state, foot contacts, rates, counters).

use serde::Deserialize;

/// The largest message the server reads; longer ones are dropped.
pub const MAX_MESSAGE_BYTES: usize = 4096;

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ClientMessage {
    /// The velocity (and optionally height) command of one robot.
    Command {
        #[serde(default)]
        env: usize,
        vx: f64,
        vy: f64,
        wz: f64,
        #[serde(default)]
        height: Option<f64>,
    },
    /// Start a jump.
    Jump {
        #[serde(default)]
        env: usize,
    },
    Pause {
        paused: bool,
    },
    /// Every robot back to its start.
    Reset,
    /// A push: `dv` (world frame, m/s) or, without it, a random sideways one.
    Push {
        #[serde(default)]
        env: usize,
        #[serde(default)]
        dv: Option<[f64; 2]>,
    },
    /// A mouse spring from `point` (in the body's frame) on `body` towards
    /// `target` (world frame), held until `release`.
    Drag {
        #[serde(default)]
        env: usize,
        body: usize,
        point: [f64; 3],
        target: [f64; 3],
    },
    Release {
        #[serde(default)]
        env: usize,
    },
}

impl ClientMessage {
    fn numbers(&self) -> Vec<f64> {
        match self {
            ClientMessage::Command {
                vx, vy, wz, height, ..
            } => [*vx, *vy, *wz, height.unwrap_or(0.0)].to_vec(),
            ClientMessage::Push { dv, .. } => dv.map_or(Vec::new(), |d| d.to_vec()),
            ClientMessage::Drag { point, target, .. } => {
                point.iter().chain(target).copied().collect()
            }
            _ => Vec::new(),
        }
    }

    fn env(&self) -> Option<usize> {
        match self {
            ClientMessage::Command { env, .. }
            | ClientMessage::Jump { env }
            | ClientMessage::Push { env, .. }
            | ClientMessage::Drag { env, .. }
            | ClientMessage::Release { env } => Some(*env),
            _ => None,
        }
    }
}

/// Parses and checks one message from a page, for a session with `envs`
/// robots of `bodies` bodies. The error says why it was dropped.
pub fn parse(text: &str, envs: usize, bodies: usize) -> Result<ClientMessage, String> {
    if text.len() > MAX_MESSAGE_BYTES {
        return Err(format!(
            "message of {} bytes (at most {MAX_MESSAGE_BYTES})",
            text.len()
        ));
    }
    let msg: ClientMessage = serde_json::from_str(text).map_err(|e| e.to_string())?;
    if msg.numbers().iter().any(|x| !x.is_finite()) {
        return Err("numbers must be finite".into());
    }
    if let Some(env) = msg.env() {
        if env >= envs {
            return Err(format!("env {env} (there are {envs})"));
        }
    }
    if let ClientMessage::Drag { body, .. } = msg {
        if body >= bodies {
            return Err(format!("body {body} (there are {bodies})"));
        }
    }
    Ok(msg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn good_messages_parse_and_bad_ones_say_why() {
        assert_eq!(
            parse(r#"{"type":"command","vx":0.5,"vy":0,"wz":-1}"#, 1, 13),
            Ok(ClientMessage::Command {
                env: 0,
                vx: 0.5,
                vy: 0.0,
                wz: -1.0,
                height: None
            })
        );
        assert_eq!(
            parse(r#"{"type":"jump"}"#, 1, 13),
            Ok(ClientMessage::Jump { env: 0 })
        );
        for (bad, why) in [
            ("not json", "expected"),
            (r#"{"type":"fly"}"#, "unknown variant"),
            (
                r#"{"type":"command","vx":"fast","vy":0,"wz":0}"#,
                "invalid type",
            ),
            (r#"{"type":"command","vx":1e999,"vy":0,"wz":0}"#, ""),
            (r#"{"type":"jump","env":3}"#, "env 3"),
            (r#"{"type":"jump","height":3}"#, "unknown field"),
            (
                r#"{"type":"drag","body":99,"point":[0,0,0],"target":[0,0,1]}"#,
                "body 99",
            ),
        ] {
            let err = parse(bad, 2, 13).unwrap_err();
            assert!(err.contains(why), "{bad}: {err}");
        }
        let long = format!(r#"{{"type":"reset","pad":"{}"}}"#, "x".repeat(5000));
        assert!(parse(&long, 1, 13).unwrap_err().contains("bytes"));
    }
}
