//! The reward terms of SPEC §5, each a pure function of the quantities it
//! reads. Weights are per-second rates; the environment multiplies them by
//! dt. Penalties return positive magnitudes; the weight's sign (negative in
//! the presets) makes them penalties.

use serde::{Deserialize, Serialize};

/// How a tracking kernel divides the squared error.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum KernelForm {
    /// `exp(−e² / σ²)`, as the seed report writes it.
    #[default]
    SigmaSquared,
    /// `exp(−e² / σ)`, as Genesis' go2 example computes it.
    Sigma,
}

/// The tracking kernel `exp(−e²/σ²)` (or `exp(−e²/σ)`).
pub fn tracking(error_squared: f64, sigma: f64, form: KernelForm) -> f64 {
    match form {
        KernelForm::SigmaSquared => (-error_squared / (sigma * sigma)).exp(),
        KernelForm::Sigma => (-error_squared / sigma).exp(),
    }
}

/// Linear-velocity tracking: ‖v_cmd,xy − v_xy‖² through the kernel.
pub fn lin_vel_tracking(cmd: [f64; 2], vel: [f64; 2], sigma: f64, form: KernelForm) -> f64 {
    let e = (cmd[0] - vel[0]).powi(2) + (cmd[1] - vel[1]).powi(2);
    tracking(e, sigma, form)
}

/// Yaw-rate tracking.
pub fn yaw_rate_tracking(cmd: f64, wz: f64, sigma: f64, form: KernelForm) -> f64 {
    tracking((cmd - wz).powi(2), sigma, form)
}

/// One foot's clearance penalty: (`target` − its height over the highest
/// `ground` at it and 5 and 10 cm ahead along its horizontal velocity
/// `v`)², where positive, × its horizontal speed. A foot standing still
/// pays nothing; looking ahead makes a foot swinging low towards a riser
/// pay before it hits it, so that on stairs a swing must clear the next
/// tread, not the one it leaves.
pub fn foot_clearance(
    p: [f64; 3],
    v: [f64; 2],
    target: f64,
    ground: impl Fn(f64, f64) -> f64,
) -> f64 {
    let speed = (v[0] * v[0] + v[1] * v[1]).sqrt();
    if speed < 1e-9 {
        return 0.0;
    }
    let (ux, uy) = (v[0] / speed, v[1] / speed);
    let highest = [0.0, 0.05, 0.1]
        .iter()
        .map(|d| ground(p[0] + d * ux, p[1] + d * uy))
        .fold(f64::NEG_INFINITY, f64::max);
    let deficit = (target - (p[2] - highest)).max(0.0);
    deficit * deficit * speed
}

/// The trot indicator: 1 when one diagonal pair of feet (`a`, `b`: each
/// pair's contacts) is on the ground and the other in the air.
pub fn trot(a: [bool; 2], b: [bool; 2]) -> f64 {
    let (a_down, b_down) = (a[0] && a[1], b[0] && b[1]);
    let (a_up, b_up) = (!a[0] && !a[1], !b[0] && !b[1]);
    if (a_down && b_up) || (a_up && b_down) {
        1.0
    } else {
        0.0
    }
}

/// Base-height tracking.
pub fn height_tracking(cmd: f64, height: f64, sigma: f64, form: KernelForm) -> f64 {
    tracking((cmd - height).powi(2), sigma, form)
}

/// ‖a_t − a_{t−1}‖²
pub fn action_rate(action: &[f64], previous: &[f64]) -> f64 {
    action
        .iter()
        .zip(previous)
        .map(|(a, b)| (a - b).powi(2))
        .sum()
}

/// Σ (q − q_default)²
pub fn pose_deviation(q: &[f64], default: &[f64]) -> f64 {
    q.iter().zip(default).map(|(a, b)| (a - b).powi(2)).sum()
}

/// v_z²
pub fn vertical_velocity(vz: f64) -> f64 {
    vz * vz
}

/// Σ τ²
pub fn torque(tau: &[f64]) -> f64 {
    tau.iter().map(|t| t * t).sum()
}

/// roll² + pitch²
pub fn orientation(roll: f64, pitch: f64) -> f64 {
    roll * roll + pitch * pitch
}

/// Take-off reward: `w_h exp(−(h_jump − h)²/σ²) + w_v 1[v_z > 0] v_z`;
/// with `to_apex`, the velocity term only while `h < h_jump`.
pub fn takeoff(
    apex: f64,
    height: f64,
    vz: f64,
    sigma: f64,
    w_height: f64,
    w_vel: f64,
    to_apex: bool,
) -> f64 {
    let rising = if to_apex && height >= apex {
        0.0
    } else {
        vz.max(0.0)
    };
    w_height * (-(apex - height).powi(2) / (sigma * sigma)).exp() + w_vel * rising
}

/// Apex bonus, once per jump: `w exp(−(h_jump − h_peak)²/σ²)`.
pub fn apex(apex: f64, peak: f64, sigma: f64, weight: f64) -> f64 {
    weight * (-(apex - peak).powi(2) / (sigma * sigma)).exp()
}

/// Landing reward: `w exp(−‖v_base‖²/σ²)`.
pub fn landing(speed_squared: f64, sigma: f64, weight: f64) -> f64 {
    weight * (-speed_squared / (sigma * sigma)).exp()
}

/// Σ ((q̇ − q̇_last) / dt)²: joint acceleration over one policy step.
pub fn joint_acceleration(v: &[f64], last: &[f64], dt: f64) -> f64 {
    v.iter()
        .zip(last)
        .map(|(a, b)| ((a - b) / dt).powi(2))
        .sum()
}

/// Σ of how far each joint is past its soft limits (rad; 0 inside them).
pub fn joint_limit(q: &[f64], lower: &[f64], upper: &[f64]) -> f64 {
    q.iter()
        .zip(lower.iter().zip(upper))
        .map(|(&x, (&lo, &hi))| (lo - x).max(0.0) + (x - hi).max(0.0))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_other_robots_terms_match_hand_computed_values() {
        // (0.5 − 0.1)/0.02 = 20, (−1 − 0)/0.02 = −50: 400 + 2500.
        let a = joint_acceleration(&[0.5, -1.0], &[0.1, 0.0], 0.02);
        assert!((a - 2900.0).abs() < 1e-9, "{a}");
        // 0.3 below the first joint's lower limit, inside the second's.
        let l = joint_limit(&[-1.3, 0.2], &[-1.0, -1.0], &[1.0, 1.0]);
        assert!((l - 0.3).abs() < 1e-12, "{l}");
        assert_eq!(
            joint_limit(&[2.0], &[f64::NEG_INFINITY], &[f64::INFINITY]),
            0.0
        );
    }

    #[test]
    fn kernels_match_hand_computed_values() {
        // e² = 0.0625 = σ²: exp(−1).
        let v = lin_vel_tracking([1.0, 0.0], [0.75, 0.0], 0.25, KernelForm::SigmaSquared);
        assert!((v - (-1.0_f64).exp()).abs() < 1e-15);
        // Genesis' form: exp(−0.0625/0.25) = exp(−0.25).
        let g = lin_vel_tracking([1.0, 0.0], [0.75, 0.0], 0.25, KernelForm::Sigma);
        assert!((g - (-0.25_f64).exp()).abs() < 1e-15);
        assert!(
            (yaw_rate_tracking(0.5, 0.0, 0.25, KernelForm::SigmaSquared) - (-4.0_f64).exp()).abs()
                < 1e-15
        );
        assert!(
            (height_tracking(0.3, 0.2, 0.1, KernelForm::SigmaSquared) - (-1.0_f64).exp()).abs()
                < 1e-12
        );
        assert_eq!(
            lin_vel_tracking([0.3, -0.2], [0.3, -0.2], 0.25, KernelForm::SigmaSquared),
            1.0
        );
    }

    #[test]
    fn only_a_trots_swing_earns_the_trot_term() {
        let (down, up) = ([true, true], [false, false]);
        // A trot's two swing phases.
        assert_eq!(trot(down, up), 1.0);
        assert_eq!(trot(up, down), 1.0);
        // Standing, or a pronk's flight.
        assert_eq!(trot(down, down), 0.0);
        assert_eq!(trot(up, up), 0.0);
        // A bound or a pace: each diagonal pair split.
        assert_eq!(trot([true, false], [true, false]), 0.0);
        assert_eq!(trot([false, true], [true, false]), 0.0);
        // Three feet down.
        assert_eq!(trot(down, [true, false]), 0.0);
    }

    #[test]
    fn foot_clearance_matches_hand_computed_values() {
        let flat = |_: f64, _: f64| 0.0;
        // 4 cm up at 2 m/s: (0.1 − 0.04)² × 2.
        assert!((foot_clearance([0.0, 0.0, 0.04], [2.0, 0.0], 0.1, flat) - 0.0072).abs() < 1e-12);
        // Above the target, or standing: nothing.
        assert_eq!(foot_clearance([0.0, 0.0, 0.12], [2.0, 0.0], 0.1, flat), 0.0);
        assert_eq!(foot_clearance([0.0, 0.0, 0.0], [0.0, 0.0], 0.1, flat), 0.0);
        // A 15 cm riser at x = 1: a foot 12 cm up, 4 cm before it, moving
        // towards it at 1 m/s pays for the tread ahead: (0.1 − (0.12 − 0.15))²;
        // moving away (or sideways along it) it pays nothing.
        let step = |x: f64, _: f64| if x >= 1.0 { 0.15 } else { 0.0 };
        let toward = foot_clearance([0.96, 0.0, 0.12], [1.0, 0.0], 0.1, step);
        assert!((toward - 0.13f64.powi(2)).abs() < 1e-12, "{toward}");
        assert_eq!(
            foot_clearance([0.96, 0.0, 0.12], [-1.0, 0.0], 0.1, step),
            0.0
        );
        assert_eq!(
            foot_clearance([0.96, 0.0, 0.12], [0.0, 1.0], 0.1, step),
            0.0
        );
        // 12 cm before it, the look-ahead (10 cm) does not reach it.
        assert_eq!(
            foot_clearance([0.88, 0.0, 0.12], [1.0, 0.0], 0.1, step),
            0.0
        );
    }

    #[test]
    fn penalties_match_hand_computed_values() {
        assert_eq!(action_rate(&[1.0, 2.0], &[0.5, 2.5]), 0.5);
        assert!((pose_deviation(&[0.1, 0.8, -1.5], &[0.0, 0.8, -1.3]) - 0.05).abs() < 1e-15);
        assert_eq!(vertical_velocity(-0.5), 0.25);
        assert_eq!(torque(&[3.0, -4.0]), 25.0);
        assert!((orientation(0.1, -0.2) - 0.05).abs() < 1e-15);
    }

    #[test]
    fn jump_terms_match_hand_computed_values() {
        // At the apex: 500 + 100·0 (falling has no velocity reward).
        assert_eq!(takeoff(0.6, 0.6, -0.1, 0.1, 500.0, 100.0, false), 500.0);
        // σ below the apex while rising at 2 m/s: 500 e⁻¹ + 200.
        let t = takeoff(0.6, 0.5, 2.0, 0.1, 500.0, 100.0, false);
        assert!((t - (500.0 * (-1.0_f64).exp() + 200.0)).abs() < 1e-9);
        // Capped at the apex: the same below it, no velocity term above it.
        assert_eq!(takeoff(0.6, 0.5, 2.0, 0.1, 500.0, 100.0, true), t);
        let above = takeoff(0.6, 0.7, 2.0, 0.1, 500.0, 100.0, true);
        assert!((above - 500.0 * (-1.0_f64).exp()).abs() < 1e-9);
        // The apex bonus: 0.1 short of a 0.5 m apex with σ = 0.2: w e^(−1/4).
        assert!((apex(0.5, 0.4, 0.2, 80.0) - 80.0 * (-0.25_f64).exp()).abs() < 1e-12);
        assert!((landing(0.25, 0.5, 10.0) - 10.0 * (-1.0_f64).exp()).abs() < 1e-12);
    }
}
