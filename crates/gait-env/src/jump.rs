//! The jump state machine (SPEC §5), a pure function that tests can drive.
//!
//! ```text
//!   Idle ──trigger──▶ Prepare ──prepare_s elapsed──▶ TakeOff
//!   TakeOff ──touchdown: rose (v_z > rise_speed), now falling (v_z ≤ 0) with a foot down;
//!             or takeoff_s elapsed without rising; or 2 × takeoff_s in all──▶ Landing
//!   Landing ──≥ min_feet on the ground and speed < settle_speed for settle_s,
//!             or landing_s elapsed──▶ Idle
//! ```
//!
//! While the state is not `Idle` a jump is active: the observation's jump
//! flag is 1, the height command is the commanded apex, the vertical
//! velocity penalty is off, and the phase's reward terms apply:
//! Prepare relaxes the pose and orientation penalties to 10 %; TakeOff adds
//! `500 exp(−(h_jump − h)²/σ²) + 100 1[v_z > 0] v_z`; Landing adds
//! `10 exp(−‖v‖²/0.5²)` and doubles the orientation penalty.
//!
//! Take-off lasts through the flight, to touchdown, not just to the apex:
//! when it ended at the apex, a policy earned the height term longer by
//! stretching its legs for the whole window than by hopping, and learned to
//! stretch.

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum JumpPhase {
    #[default]
    Idle,
    /// Crouch before the take-off.
    Prepare,
    /// Push off and rise to the apex.
    TakeOff,
    /// Fall, touch down and settle.
    Landing,
}

/// Timings and thresholds of the state machine, and the jump reward terms.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JumpConfig {
    /// Time spent crouching after the trigger (s).
    pub prepare_s: f64,
    /// Longest take-off without lifting off (s); twice this is the longest
    /// take-off in all.
    pub takeoff_s: f64,
    /// Upward speed that counts as having left the ground (m/s).
    pub rise_speed: f64,
    /// Longest landing phase (s).
    pub landing_s: f64,
    /// Time the robot must stand settled to end the landing (s).
    pub settle_s: f64,
    /// Base speed below which the robot counts as settled (m/s).
    pub settle_speed: f64,
    /// Feet on the ground needed to count as landed.
    pub min_feet: usize,
    /// Nominal duration of a jump, over which the phase observation runs 0 → 1 (s).
    pub nominal_s: f64,
    /// Take-off: height kernel weight and σ, upward-velocity weight (per second).
    pub height_weight: f64,
    pub height_sigma: f64,
    pub velocity_weight: f64,
    /// Pay the upward-velocity term only while the base is below the
    /// commanded apex. Its integral is then the rise up to the apex, which
    /// a hop to the command maximises; uncapped (the seed), it pays for
    /// any height, and policies trained with it jumped 0.3 m over the
    /// command.
    pub velocity_to_apex: bool,
    /// Apex bonus, paid once when the take-off ends:
    /// `apex_weight exp(−(h_jump − h_peak)²/apex_sigma²)`, with `h_peak` the
    /// highest base height of the take-off. Not in the seed (0 there): the
    /// per-second height kernel pays for time spent high, which standing
    /// tall also earns; this pays for how high the jump went.
    pub apex_weight: f64,
    pub apex_sigma: f64,
    /// Pay the apex bonus only for a take-off in which every foot left the
    /// ground: a jump, not a stretch of the legs (false in the seed).
    pub apex_needs_flight: bool,
    /// Take-off speed bonus, paid once when the take-off ends:
    /// `w min(v_peak / v_needed, 1)`, with `v_peak` the fastest upward
    /// speed of the take-off and `v_needed = √(2 g (h_jump − h_start))` the
    /// speed a ballistic rise from the take-off's start height needs to
    /// reach the commanded apex. It pays for the push that a jump needs and
    /// a slow stretch lacks, and grows smoothly from a stretch to a jump
    /// (0 in the seed).
    pub takeoff_speed_weight: f64,
    /// Landing: soft-landing weight (per second) and speed σ.
    pub landing_weight: f64,
    pub landing_sigma: f64,
    /// Penalty scales: pose and orientation while preparing, orientation while landing.
    pub prepare_penalty_scale: f64,
    pub landing_orientation_scale: f64,
    /// Scale of the velocity- and yaw-tracking rewards while a jump is
    /// active (1 in the seed). Below 1, a jump no longer costs tracking
    /// reward: a robot in the air cannot follow a walking command, and
    /// with full tracking the safest jump was the smallest hop.
    pub tracking_scale: f64,
}

impl Default for JumpConfig {
    fn default() -> Self {
        Self {
            prepare_s: 0.3,
            takeoff_s: 0.3,
            rise_speed: 0.3,
            landing_s: 1.0,
            settle_s: 0.2,
            settle_speed: 0.5,
            min_feet: 3,
            nominal_s: 1.2,
            height_weight: 500.0,
            height_sigma: 0.1,
            velocity_weight: 100.0,
            velocity_to_apex: false,
            apex_weight: 0.0,
            apex_sigma: 0.1,
            apex_needs_flight: false,
            takeoff_speed_weight: 0.0,
            landing_weight: 10.0,
            landing_sigma: 0.5,
            prepare_penalty_scale: 0.1,
            landing_orientation_scale: 2.0,
            tracking_scale: 1.0,
        }
    }
}

/// The state of one environment's jump.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct JumpState {
    pub phase: JumpPhase,
    /// Time in the current phase (s).
    pub in_phase: f64,
    /// Time since the trigger (s).
    pub since_trigger: f64,
    /// Whether the base has risen faster than `rise_speed` in this take-off.
    pub rose: bool,
    /// Time the robot has been settled during landing (s).
    pub settled: f64,
    /// The commanded apex height (m).
    pub apex: f64,
    /// The highest base height of this take-off so far (m).
    pub peak: f64,
    /// Whether every foot has been off the ground in this take-off.
    pub flew: bool,
    /// The base height when the take-off began (m).
    pub start: f64,
    /// The fastest upward base speed of this take-off so far (m/s).
    pub vz_peak: f64,
}

/// What the machine reads of the robot each step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JumpInputs {
    pub vz: f64,
    pub height: f64,
    pub speed: f64,
    pub feet_on_ground: usize,
}

impl JumpState {
    pub fn active(&self) -> bool {
        self.phase != JumpPhase::Idle
    }

    /// Starts a jump to `apex` if none is running.
    pub fn trigger(&mut self, apex: f64) {
        if !self.active() {
            *self = JumpState {
                phase: JumpPhase::Prepare,
                apex,
                ..JumpState::default()
            };
        }
    }

    /// The phase observation: 0 → 1 over the nominal duration, 0 when idle.
    pub fn phase_fraction(&self, cfg: &JumpConfig) -> f64 {
        if self.active() {
            (self.since_trigger / cfg.nominal_s).min(1.0)
        } else {
            0.0
        }
    }
}

/// Whether the step from `before` to `after` ended a take-off (the moment
/// the apex bonus is paid).
pub fn took_off(before: &JumpState, after: &JumpState) -> bool {
    before.phase == JumpPhase::TakeOff && after.phase != JumpPhase::TakeOff
}

/// Standard gravity (m/s²), for the take-off speed a jump needs.
const G: f64 = 9.81;

/// The bonuses the take-off that just ended in `s` earns (once per jump):
/// the apex bonus and the take-off speed bonus.
pub fn apex_bonus(s: &JumpState, cfg: &JumpConfig) -> f64 {
    let apex = if cfg.apex_weight == 0.0 || (cfg.apex_needs_flight && !s.flew) {
        0.0
    } else {
        crate::rewards::apex(s.apex, s.peak, cfg.apex_sigma, cfg.apex_weight)
    };
    let speed = if cfg.takeoff_speed_weight == 0.0 {
        0.0
    } else {
        // At least 1 cm to rise, so a start above the apex asks for a hop.
        let needed = (2.0 * G * (s.apex - s.start).max(0.01)).sqrt();
        cfg.takeoff_speed_weight * (s.vz_peak.max(0.0) / needed).min(1.0)
    };
    apex + speed
}

/// Advances the machine by `dt` (pure).
pub fn step(state: JumpState, inputs: &JumpInputs, cfg: &JumpConfig, dt: f64) -> JumpState {
    let mut s = state;
    if !s.active() {
        return s;
    }
    s.in_phase += dt;
    s.since_trigger += dt;
    let enter = |s: &mut JumpState, phase| {
        s.phase = phase;
        s.in_phase = 0.0;
    };
    match s.phase {
        JumpPhase::Idle => {}
        JumpPhase::Prepare => {
            if s.in_phase >= cfg.prepare_s {
                enter(&mut s, JumpPhase::TakeOff);
                s.peak = inputs.height;
                s.start = inputs.height;
            }
        }
        JumpPhase::TakeOff => {
            s.rose |= inputs.vz > cfg.rise_speed;
            s.flew |= inputs.feet_on_ground == 0;
            s.vz_peak = s.vz_peak.max(inputs.vz);
            s.peak = s.peak.max(inputs.height);
            let touchdown = s.rose && inputs.vz <= 0.0 && inputs.feet_on_ground > 0;
            let never_rose = !s.rose && s.in_phase >= cfg.takeoff_s;
            if touchdown || never_rose || s.in_phase >= 2.0 * cfg.takeoff_s {
                enter(&mut s, JumpPhase::Landing);
            }
        }
        JumpPhase::Landing => {
            let settled = inputs.feet_on_ground >= cfg.min_feet && inputs.speed < cfg.settle_speed;
            s.settled = if settled { s.settled + dt } else { 0.0 };
            if s.settled >= cfg.settle_s || s.in_phase >= cfg.landing_s {
                s = JumpState::default();
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A take-off with one foot down throughout is a stretch: with
    /// `apex_needs_flight` it earns no bonus; once every foot is up it earns
    /// `w exp(−(apex − peak)²/σ²)`.
    #[test]
    fn the_apex_bonus_can_require_a_flight() {
        let cfg = JumpConfig {
            prepare_s: 0.0,
            apex_weight: 10.0,
            apex_sigma: 0.1,
            apex_needs_flight: true,
            ..JumpConfig::default()
        };
        let mut s = JumpState::default();
        s.trigger(0.5);
        let run = |mut s: JumpState, feet: usize| {
            for (vz, h) in [(0.0, 0.3), (1.0, 0.35), (0.5, 0.4), (-0.1, 0.39)] {
                s = step(
                    s,
                    &JumpInputs {
                        vz,
                        height: h,
                        speed: vz.abs(),
                        feet_on_ground: if vz > 0.0 { feet } else { 1 },
                    },
                    &cfg,
                    0.02,
                );
            }
            s
        };
        let stretched = run(s, 1);
        assert_eq!(stretched.phase, JumpPhase::Landing);
        assert!(!stretched.flew);
        assert_eq!(apex_bonus(&stretched, &cfg), 0.0);
        let jumped = run(s, 0);
        assert!(jumped.flew);
        assert!((jumped.peak - 0.4).abs() < 1e-12);
        let expected = 10.0 * (-(0.1f64 * 0.1) / 0.01).exp();
        assert!((apex_bonus(&jumped, &cfg) - expected).abs() < 1e-12);
        let ungated = JumpConfig {
            apex_needs_flight: false,
            takeoff_speed_weight: 0.0,
            ..cfg.clone()
        };
        assert!((apex_bonus(&stretched, &ungated) - expected).abs() < 1e-12);
    }

    /// The take-off speed bonus: `w min(v_peak / √(2 g (apex − start)), 1)`.
    #[test]
    fn the_takeoff_speed_bonus_pays_for_the_push_a_jump_needs() {
        let cfg = JumpConfig {
            prepare_s: 0.0,
            apex_weight: 0.0,
            takeoff_speed_weight: 4.0,
            ..JumpConfig::default()
        };
        let mut s = JumpState::default();
        s.trigger(0.5);
        let inputs = |vz: f64, height: f64| JumpInputs {
            vz,
            height,
            speed: vz.abs(),
            feet_on_ground: 4,
        };
        s = step(s, &inputs(0.0, 0.3), &cfg, 0.02);
        assert_eq!((s.phase, s.start), (JumpPhase::TakeOff, 0.3));
        s = step(s, &inputs(0.8, 0.32), &cfg, 0.02);
        s = step(s, &inputs(0.6, 0.34), &cfg, 0.02);
        assert_eq!(s.vz_peak, 0.8);
        // v_needed = √(2 · 9.81 · 0.2) = 1.981 m/s.
        let expected = 4.0 * 0.8 / (2.0f64 * 9.81 * 0.2).sqrt();
        assert!((apex_bonus(&s, &cfg) - expected).abs() < 1e-12);
        s.vz_peak = 3.0;
        assert_eq!(apex_bonus(&s, &cfg), 4.0, "capped at the weight");
    }

    /// A scripted jump: crouch, push off, rise, fall, touch down, settle.
    #[test]
    fn a_scripted_jump_passes_through_every_state_in_order() {
        let cfg = JumpConfig::default();
        let dt = 0.02;
        let mut s = JumpState::default();
        assert_eq!(s.phase, JumpPhase::Idle);
        s.trigger(0.6);
        let mut visited = vec![s.phase];
        let mut t = 0.0;
        while t < 3.0 {
            // Standing for 0.3 s, rising at 2 m/s decelerating under gravity,
            // then on the ground again and slowing down.
            let (vz, feet): (f64, usize) = if t < 0.32 {
                (0.0, 4)
            } else if t < 0.32 + 0.4 {
                (2.0 - 9.81 * (t - 0.32), 0)
            } else if t < 0.32 + 0.45 {
                (-1.9, 0)
            } else {
                (0.0, 4)
            };
            let speed = if t < 0.9 { vz.abs() } else { 0.1 };
            s = step(
                s,
                &JumpInputs {
                    vz,
                    height: 0.3,
                    speed,
                    feet_on_ground: feet,
                },
                &cfg,
                dt,
            );
            if visited.last() != Some(&s.phase) {
                visited.push(s.phase);
            }
            t += dt;
        }
        assert_eq!(
            visited,
            [
                JumpPhase::Prepare,
                JumpPhase::TakeOff,
                JumpPhase::Landing,
                JumpPhase::Idle
            ]
        );
    }

    #[test]
    fn take_off_lasts_through_the_flight_to_touchdown() {
        let cfg = JumpConfig::default();
        let mut s = JumpState {
            phase: JumpPhase::TakeOff,
            apex: 0.6,
            ..Default::default()
        };
        let at = |vz: f64, feet: usize| JumpInputs {
            vz,
            height: 0.3,
            speed: vz.abs(),
            feet_on_ground: feet,
        };
        s = step(s, &at(1.0, 0), &cfg, 0.02);
        assert_eq!(s.phase, JumpPhase::TakeOff);
        // Past the apex, still in the air: still taking off.
        s = step(s, &at(-0.5, 0), &cfg, 0.02);
        assert_eq!(s.phase, JumpPhase::TakeOff);
        // A foot down while falling: touchdown.
        s = step(s, &at(-1.0, 1), &cfg, 0.02);
        assert_eq!(s.phase, JumpPhase::Landing);
        // Never rising: the take-off times out after takeoff_s.
        let mut s = JumpState {
            phase: JumpPhase::TakeOff,
            apex: 0.6,
            ..Default::default()
        };
        // (Within a step: the phase clock sums 0.02 s steps in floating point.)
        let steps = (cfg.takeoff_s / 0.02).round() as usize;
        let first_landing = |s: &mut JumpState, inputs: JumpInputs| {
            (1..=4 * steps).find(|_| {
                *s = step(*s, &inputs, &cfg, 0.02);
                s.phase == JumpPhase::Landing
            })
        };
        let k = first_landing(&mut s, at(0.0, 4)).unwrap();
        assert!(k == steps || k == steps + 1, "landing after {k} steps");
        // Rising but never coming down (held up): 2 × takeoff_s at most.
        let mut s = JumpState {
            phase: JumpPhase::TakeOff,
            apex: 0.6,
            ..Default::default()
        };
        let k = first_landing(&mut s, at(0.5, 0)).unwrap();
        assert!(
            k == 2 * steps || k == 2 * steps + 1,
            "landing after {k} steps"
        );
    }

    /// The apex bonus is paid on the step that ends the take-off, for the
    /// highest base height of the take-off.
    #[test]
    fn the_take_off_remembers_its_peak_and_says_when_it_ends() {
        let cfg = JumpConfig::default();
        let mut s = JumpState {
            phase: JumpPhase::Prepare,
            in_phase: cfg.prepare_s,
            apex: 0.5,
            ..Default::default()
        };
        let at = |vz: f64, height: f64, feet: usize| JumpInputs {
            vz,
            height,
            speed: vz.abs(),
            feet_on_ground: feet,
        };
        let mut ended = Vec::new();
        // Crouched at 0.2 m when the take-off begins, up to 0.47, down to 0.3.
        for (vz, h, feet) in [
            (0.0, 0.2, 4),
            (1.5, 0.3, 4),
            (1.0, 0.42, 0),
            (0.1, 0.47, 0),
            (-0.8, 0.44, 0),
            (-1.2, 0.3, 2),
            (-0.2, 0.28, 4),
        ] {
            let before = s;
            s = step(s, &at(vz, h, feet), &cfg, 0.02);
            ended.push(took_off(&before, &s));
        }
        assert_eq!(ended, [false, false, false, false, false, true, false]);
        assert_eq!(s.phase, JumpPhase::Landing);
        assert_eq!(s.peak, 0.47);
    }

    #[test]
    fn a_trigger_during_a_jump_is_ignored_and_the_phase_runs_to_one() {
        let cfg = JumpConfig::default();
        let mut s = JumpState::default();
        s.trigger(0.5);
        s = step(
            s,
            &JumpInputs {
                vz: 0.0,
                height: 0.3,
                speed: 0.0,
                feet_on_ground: 4,
            },
            &cfg,
            0.12,
        );
        s.trigger(0.9);
        assert_eq!(s.apex, 0.5);
        assert!((s.phase_fraction(&cfg) - 0.1).abs() < 1e-12);
        s.since_trigger = 5.0;
        assert_eq!(s.phase_fraction(&cfg), 1.0);
    }
}
