//! `gait`: train, evaluate and drive legged robots.
//!
//! Only the subcommands that work are listed; the others arrive with their
//! parts (SPEC §1).

mod bench;
mod describe;
mod dynamics_cmd;
mod env_cmd;
mod eval;
mod plot;
mod plot_cmd;
mod robot_cmd;
mod stats;
mod train;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use gait_env::terrain::Terrain;
use gait_env::RobotConfig;
use gait_model::{LoadOptions, Model, RootChoice};

#[derive(Parser)]
#[command(
    name = "gait",
    version,
    about = "Legged-robot locomotion with massively parallel RL, in Rust"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Describe a robot: bodies, joints, frames, collision geometry, mass.
    Model(ModelArgs),
    /// Mass matrix, bias forces and free accelerations of given states, in
    /// Pinocchio's conventions (JSON in, JSON out).
    Dynamics(DynamicsArgs),
    /// The locomotion task: its observation layout, reward terms and command ranges.
    Env(EnvArgs),
    /// Robot files: what the task will use of a robot.
    #[command(subcommand)]
    Robot(RobotCommand),
    /// Measure speed against a reference timed in the same run.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Write a checkpoint's deterministic policy (the mean action, the
    /// observation normaliser built in) as ONNX: `obs` [batch, obs_dim] →
    /// `actions` [batch, action_dim].
    Export(ExportArgs),
    /// Train a policy: the task and PPO in one loop, a run folder with the
    /// config, checkpoints, TensorBoard events and metrics.csv.
    Train(TrainArgs),
    /// Test a checkpoint on a fixed, seeded set of commands, pushes and
    /// jumps: a table, eval.json and eval_velocity.png.
    Eval(EvalArgs),
    /// Redraw a figure from its files: a run's learning curve, an eval's
    /// velocity panels, or the sim-to-sim comparison.
    #[command(subcommand)]
    Plot(plot_cmd::PlotCommand),
    /// Run the robot live in real time and serve a page to drive it from a
    /// browser (W/S, A/D, Q/E, J; pushes and mouse drags; live plots).
    Play(PlayArgs),
}

#[derive(Subcommand)]
enum RobotCommand {
    /// Load a robot file and print what the task will use: joints in policy
    /// order with their gains and limits, feet, termination and penalty
    /// bodies, mirror pairs, mass, and the height it settles to under PD.
    Check {
        /// A robot file, or a built-in robot's name (go2).
        #[arg(value_name = "FILE|NAME")]
        robot: String,
        /// Folders where `package://` names are looked up (repeatable).
        #[arg(long = "package-path", value_name = "DIR")]
        package_paths: Vec<PathBuf>,
    },
}

/// Which robot file to use.
#[derive(Args, Clone, Default)]
struct RobotFileArgs {
    /// A robot file (TOML: the URDF, joints, gains, feet, contact bodies;
    /// robots/go2/robot.toml is one) or a built-in robot's name (go2).
    /// Default: the Go2, or the robot a checkpoint was trained on.
    #[arg(long, value_name = "FILE|NAME")]
    robot: Option<String>,
    /// Folders where the URDF's `package://` names are looked up
    /// (repeatable; GAIT_PACKAGE_PATH, ROS_PACKAGE_PATH and PyPI's
    /// example-robot-data are searched too).
    #[arg(long = "package-path", value_name = "DIR")]
    package_paths: Vec<PathBuf>,
}

impl RobotFileArgs {
    /// The robot file given, if any.
    fn file(&self) -> Result<Option<RobotConfig>> {
        Ok(self.robot.as_deref().map(RobotConfig::find).transpose()?)
    }

    /// `trained` (a checkpoint's robot), refusing a different `--robot`.
    fn check_trained(&self, trained: &RobotConfig, checkpoint: &std::path::Path) -> Result<()> {
        if let Some(given) = self.file()? {
            if !given.same_robot(trained) {
                anyhow::bail!(
                    "{} was trained on robot '{}' (URDF SHA-256 {}), not on --robot {} ('{}'); \
                     leave --robot out to use the checkpoint's robot",
                    checkpoint.display(),
                    trained.name,
                    short_hash(&trained.urdf_sha256),
                    self.robot.as_deref().unwrap_or_default(),
                    given.name
                );
            }
        }
        Ok(())
    }

    /// Loads the robot's model and records its URDF's hash in `robot`.
    fn model(&self, robot: &mut RobotConfig) -> Result<Model> {
        let (model, hash) = robot.load_model(&self.package_paths)?;
        robot.urdf_sha256 = hash;
        Ok(model)
    }
}

fn short_hash(hash: &str) -> &str {
    if hash.is_empty() {
        "not recorded"
    } else {
        &hash[..hash.len().min(12)]
    }
}

#[derive(Args)]
struct TrainArgs {
    #[command(flatten)]
    robot: RobotFileArgs,
    /// `cpu` (the default: walks, turns and jumps after ~30 min on a 2-core
    /// CPU), `cpu-walk` (walking and turning only, with a bigger network),
    /// `seed` (SPEC exactly: 4096 environments, 1500 iterations), `tiny`
    /// (a smoke test), `walk` (the default without jumps, for any
    /// --robot), `rough` (`walk` on the terrain grid with the height
    /// scan), or a robot's own: `a1`, `anymal-b`, `b1`.
    #[arg(long, default_value = "cpu")]
    preset: String,
    /// A TOML file over the preset: sections [run], [env] and [ppo]
    /// (`gait train --print-config` prints them all).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// `key.path=value` overrides, e.g. `--set ppo.learning_rate=5e-4 --set env.rewards.lin_vel=2`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Parallel environments.
    #[arg(long)]
    envs: Option<usize>,
    /// Learning iterations in all (with --resume: the new end).
    #[arg(long)]
    iterations: Option<u64>,
    /// The run folder (default: runs/PRESET-DATE-TIME).
    #[arg(long, value_name = "DIR")]
    run_dir: Option<PathBuf>,
    /// Go on with a run (its folder or a checkpoint in it; alone: the newest under runs/).
    #[arg(long, value_name = "RUN", num_args = 0..=1, default_missing_value = "")]
    resume: Option<PathBuf>,
    /// Random seed of the environments and the learner.
    #[arg(long)]
    seed: Option<u64>,
    /// Print the resolved configuration as TOML and exit.
    #[arg(long)]
    print_config: bool,
}

#[derive(Args)]
struct EvalArgs {
    /// The checkpoint to test (default: the pretrained Go2 in policies/go2/).
    #[arg(long, value_name = "FILE", default_value_os_t = pretrained())]
    checkpoint: PathBuf,
    #[command(flatten)]
    robot: RobotFileArgs,
    /// Environments per scenario (14 scenarios).
    #[arg(long, default_value_t = 32)]
    envs: usize,
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Where eval.json and eval_velocity.png go (default: beside the checkpoint).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print the JSON report instead of the table.
    #[arg(long)]
    json: bool,
    /// The terrain courses instead of the flat scenarios: stairs 10 and
    /// 15 cm up and down, a 20° slope, 5 cm rough ground, 10 cm obstacles
    /// (eval_terrain_*.json).
    #[arg(long, conflicts_with = "levels")]
    terrain: bool,
    /// With `--terrain`: each course's robots start spread evenly over ±M
    /// of its centre line (m), so that they take different paths; 0 puts
    /// them all on the line (the protocol before this option).
    #[arg(long, value_name = "M", default_value_t = eval::COURSE_SPREAD_M, requires = "terrain")]
    spread: f64,
    /// With `--terrain`: the forward command on the courses (m/s). Below
    /// the default the time given grows in proportion, so the distance
    /// the command covers stays the same; the report goes to
    /// eval_terrain_*_v<SPEED>.json.
    #[arg(long, value_name = "M/S", default_value_t = eval::COURSE_SPEED, requires = "terrain")]
    speed: f64,
    /// With `--terrain`: the robots face this many degrees to the left of
    /// the course (90: they walk it sideways, stepping right; 180:
    /// backwards), the command turned to match and the heading held
    /// there; the report goes to eval_terrain_*_h<DEG>.json.
    #[arg(
        long,
        value_name = "DEG",
        default_value_t = 0.0,
        requires = "terrain",
        allow_negative_numbers = true
    )]
    heading: f64,
    /// With `--terrain`: the robots start this far along the course (m;
    /// 0: 1 m before its feature, 1.45: over a staircase's second tread),
    /// their base as high over the ground there; progress counts from
    /// there. The report goes to eval_terrain_*_s<M>.json.
    #[arg(
        long = "start",
        value_name = "M",
        default_value_t = 0.0,
        requires = "terrain"
    )]
    start_m: f64,
    /// A terrain policy on its training grid under the curriculum for this
    /// many episodes, at nominal physics with random commands: the moves up
    /// and down per terrain kind and level, and the mean level the policy
    /// would hold (eval_levels_*.json). `--envs` is the total here.
    #[arg(long, value_name = "EPISODES")]
    levels: Option<usize>,
    /// With `--levels`: the randomisation, pushes and noise the checkpoint
    /// was trained with, not its nominal physics.
    #[arg(long, requires = "levels")]
    as_trained: bool,
    /// A TOML file of task changes over the checkpoint's task (which runs
    /// at its nominal physics: no randomisation, pushes or noise).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// `key.path=value` task changes, e.g. `--set sim.damping=2.0`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

#[derive(Args)]
struct PlayArgs {
    /// A checkpoint to drive the robot with (default: the pretrained Go2 in
    /// policies/go2/, which walks).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["onnx", "stand"])]
    checkpoint: Option<PathBuf>,
    /// No policy: the robot stands under PD.
    #[arg(long, conflicts_with = "onnx")]
    stand: bool,
    /// An ONNX policy (as `gait export` writes) instead of a checkpoint.
    #[arg(long, value_name = "FILE")]
    onnx: Option<PathBuf>,
    #[command(flatten)]
    robot: RobotFileArgs,
    #[command(flatten)]
    task: TaskArgs,
    /// Robots side by side.
    #[arg(long, default_value_t = 1)]
    envs: usize,
    /// The ground: `plane`; `grid` (the task's training grid of tiles);
    /// `courses` (gait eval's terrain courses, robot k on course k); or a
    /// terrain type with a difficulty from 0 to 1, `stairs_up:0.5` (3 × 3
    /// tiles of it; types: slope_up, slope_down, rough_slope, stairs_up,
    /// stairs_down, obstacles, stepping_stones, gap). Default: the task's.
    #[arg(long, value_name = "GROUND")]
    terrain: Option<String>,
    /// Port to serve on (0: any free port).
    #[arg(long, default_value_t = 8765)]
    port: u16,
    /// Address to bind; the default serves this machine only (use an SSH
    /// tunnel, or 0.0.0.0 on a trusted network).
    #[arg(long, default_value = "127.0.0.1")]
    bind: std::net::IpAddr,
    /// Save the session (JSON lines) to FILE when it ends.
    #[arg(long, value_name = "FILE", conflicts_with = "replay")]
    record: Option<PathBuf>,
    /// Show a recording instead of simulating.
    #[arg(long, value_name = "FILE")]
    replay: Option<PathBuf>,
}

#[derive(Args)]
struct ExportArgs {
    /// A checkpoint written by training (`model_*.safetensors`; default: the
    /// pretrained Go2 in policies/go2/).
    #[arg(long, value_name = "FILE", default_value_os_t = pretrained())]
    checkpoint: PathBuf,
    #[command(flatten)]
    robot: RobotFileArgs,
    /// Where to write the ONNX model.
    #[arg(long, value_name = "OUT.onnx", required_unless_present = "terrain")]
    onnx: Option<PathBuf>,
    /// Instead: write the checkpoint's task's terrain (`ground.terrain`)
    /// for MuJoCo into this folder: terrain.bin (a height field),
    /// terrain.xml (an MJCF with its asset and geom, to include) and
    /// terrain.json (the tiles, and gait's heights at probe points).
    #[arg(long, value_name = "DIR", conflicts_with = "onnx")]
    terrain: Option<PathBuf>,
    /// With --terrain: `gait eval --terrain`'s courses instead of the
    /// task's grid (terrain.json then names each course), drawn with
    /// eval's `--seed`.
    #[arg(long, requires = "terrain")]
    courses: bool,
    /// The courses' seed (rough ground and obstacles), as `gait eval --seed`.
    #[arg(long, default_value_t = 7, requires = "courses")]
    seed: u64,
}

/// Which task configuration to use.
#[derive(Args, Clone)]
struct TaskArgs {
    /// A built-in preset: `seed` (SPEC exactly, the default) or `genesis`;
    /// or a training preset's task as its run starts (before its stages),
    /// e.g. `rough`. `gait play --checkpoint` without a preset, file or
    /// override runs the task the checkpoint was trained on.
    #[arg(long)]
    preset: Option<String>,
    /// A TOML file over the preset.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// `key.path=value` overrides (TOML values), e.g. `--set rewards.lin_vel=2.0`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

impl TaskArgs {
    /// The robot of a robot's own training preset (`a1`), when no
    /// `--robot` names one.
    fn preset_robot(&self) -> Result<Option<RobotConfig>> {
        Ok(self
            .preset
            .as_deref()
            .and_then(train::preset_robot)
            .map(RobotConfig::builtin)
            .transpose()?)
    }

    /// No preset, file or override given.
    fn is_default(&self) -> bool {
        self.preset.is_none() && self.config.is_none() && self.overrides.is_empty()
    }

    /// The preset on `robot` (when given), the file, the overrides.
    fn load(&self, robot: Option<RobotConfig>) -> Result<gait_env::EnvConfig> {
        let text = match &self.config {
            Some(path) => Some(
                std::fs::read_to_string(path)
                    .with_context(|| format!("cannot read {}", path.display()))?,
            ),
            None => None,
        };
        let name = self
            .config
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default();
        let preset = self.preset.as_deref().unwrap_or("seed");
        let base = match gait_env::EnvConfig::preset(preset) {
            Ok(base) => match robot {
                Some(robot) => base.with_robot(robot),
                None => base,
            },
            Err(gait_env::config::ConfigError::UnknownPreset(_))
                if train::PRESETS.contains(&preset) =>
            {
                let robot = match robot {
                    Some(robot) => robot,
                    None => self.preset_robot()?.unwrap_or_else(RobotConfig::go2),
                };
                train::TrainConfig::preset_for(preset, &robot)?.env
            }
            Err(_) => anyhow::bail!(
                "unknown preset '{preset}' (tasks: seed, genesis; training presets: {})",
                train::PRESETS.join(", ")
            ),
        };
        Ok(gait_env::config::layered(
            &base,
            text.as_deref().map(|t| (name.as_str(), t)),
            &self.overrides,
        )?)
    }
}

#[derive(Args)]
struct EnvArgs {
    #[command(flatten)]
    robot: RobotFileArgs,
    #[command(flatten)]
    task: TaskArgs,
    /// Print the observation layout, the reward terms with their weights and the command ranges.
    #[arg(long)]
    describe: bool,
    /// Print the whole configuration as TOML (a starting point for --config).
    #[arg(long)]
    print_config: bool,
}

#[derive(Args)]
struct DynamicsArgs {
    #[command(flatten)]
    robot: RobotArgs,
    /// `{"states": [{"q": [..], "v": [..], "tau": [..]}, ..]}`: q with an
    /// x-y-z-w quaternion (continuous joints as cos, sin), v in the base frame,
    /// joints in Pinocchio's depth-first order.
    #[arg(long, value_name = "STATES.json")]
    states: PathBuf,
    /// Armature added to every joint's diagonal of M.
    #[arg(long, default_value_t = 0.0)]
    armature: f64,
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Mass matrix + bias + solve per world, 1/64/4096 worlds, 1/2 threads,
    /// f32/f64; Pinocchio in the same run when Python `pin` is installed.
    Dynamics {
        #[command(flatten)]
        robot: RobotArgs,
        #[arg(long)]
        json: bool,
    },
    /// Policy steps per second (dt 0.02, default substeps) at 1/64/1024/4096
    /// worlds, 1/2 threads, random PD targets; MuJoCo in the same run when
    /// Python `mujoco` is installed.
    Sim {
        #[command(flatten)]
        robot: RobotArgs,
        #[arg(long)]
        json: bool,
    },
    /// Training throughput end to end (rollout + update) of presets (by default
    /// `cpu` and `seed`) over a few iterations.
    Train {
        /// Iterations timed per preset (after one warm-up).
        #[arg(long, default_value_t = 3)]
        iterations: usize,
        /// Thread counts to time each preset at, e.g. `1,2,4,8,16` (default:
        /// 1 and this machine's cores).
        #[arg(long, value_delimiter = ',')]
        threads: Vec<usize>,
        /// The presets to time, e.g. `rough` or `cpu,seed,rough`.
        #[arg(long, value_delimiter = ',', default_value = "cpu,seed")]
        presets: Vec<String>,
        #[arg(long)]
        json: bool,
    },
    /// One PPO learning iteration and one rollout inference, for the seed's
    /// network and a small one, at 1 and 2 threads; PyTorch in the same run
    /// when Python `torch` is installed.
    Learn {
        /// Time one mini-batch step of 51,200 samples instead of a whole
        /// iteration (5 epochs of 204,800).
        #[arg(long)]
        quick: bool,
        #[arg(long)]
        json: bool,
    },
    /// The environment's own cost (observations, rewards, resets) over the
    /// physics time per step, at 4096 environments.
    Env {
        #[command(flatten)]
        task: TaskArgs,
        #[arg(long)]
        json: bool,
    },
}

/// Which robot to load.
#[derive(Args)]
struct RobotArgs {
    /// A URDF file; without it, the built-in Unitree Go2.
    #[arg(long, value_name = "FILE")]
    urdf: Option<PathBuf>,
    /// A folder where `package://NAME/...` files are looked up (repeatable;
    /// ROS_PACKAGE_PATH is searched too).
    #[arg(long = "package-path", value_name = "DIR")]
    package_paths: Vec<PathBuf>,
    /// How the root link is attached to the world.
    #[arg(long, value_enum, default_value_t = Base::Auto)]
    base: Base,
}

#[derive(Clone, Copy, ValueEnum)]
enum Base {
    /// Floating, unless the root link is a massless link named `world`.
    Auto,
    Floating,
    Fixed,
}

#[derive(Args)]
struct ModelArgs {
    #[command(flatten)]
    robot: RobotArgs,
    /// Print JSON for tools instead of text.
    #[arg(long)]
    json: bool,
}

impl RobotArgs {
    fn load(&self) -> Result<Model> {
        let mut package_paths = self.package_paths.clone();
        if let Some(ros) = std::env::var_os("ROS_PACKAGE_PATH") {
            package_paths.extend(std::env::split_paths(&ros));
        }
        let options = LoadOptions {
            package_paths,
            root: match self.base {
                Base::Auto => RootChoice::Auto,
                Base::Floating => RootChoice::Floating,
                Base::Fixed => RootChoice::Fixed,
            },
        };
        match &self.urdf {
            Some(path) => gait_model::load_file(path, &options)
                .with_context(|| format!("cannot load the robot from {}", path.display())),
            None => gait_model::parse_str(gait_model::builtin::GO2_URDF, None, &options)
                .context("the built-in Go2 failed to load"),
        }
    }
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    match cli.command {
        Command::Model(args) => {
            let model = args.robot.load()?;
            let report = describe::ModelReport::new(&model);
            if args.json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print!("{}", report.to_text());
            }
        }
        Command::Dynamics(args) => {
            let model = args.robot.load()?;
            println!(
                "{}",
                dynamics_cmd::run(&model, &args.states, args.armature)?
            );
        }
        Command::Bench(BenchCommand::Dynamics { robot, json }) => {
            let model = robot.load()?;
            print!("{}", bench::dynamics(&model, json)?);
            if json {
                println!();
            }
        }
        Command::Env(args) => {
            let cfg = args.task.load(args.robot.file()?)?;
            if args.print_config {
                print!("{}", cfg.to_toml());
            } else {
                print!("{}", env_cmd::describe(&cfg));
            }
        }
        Command::Bench(BenchCommand::Train {
            iterations,
            threads,
            presets,
            json,
        }) => {
            let threads = if threads.is_empty() {
                let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
                if cores > 1 {
                    vec![1, cores]
                } else {
                    vec![1]
                }
            } else {
                threads
            };
            if threads.contains(&0) {
                anyhow::bail!("--threads: thread counts start at 1 (got {threads:?})");
            }
            print!(
                "{}",
                bench::train(iterations.max(1), &threads, &presets, json)?
            );
            if json {
                println!();
            }
        }
        Command::Bench(BenchCommand::Learn { quick, json }) => {
            print!("{}", bench::learn(quick, json)?);
            if json {
                println!();
            }
        }
        Command::Robot(RobotCommand::Check {
            robot,
            package_paths,
        }) => {
            let robot = RobotConfig::find(&robot)?;
            print!("{}", robot_cmd::check(robot, &package_paths)?);
        }
        Command::Bench(BenchCommand::Env { task, json }) => {
            let cfg = task.load(None)?;
            print!("{}", env_cmd::bench(cfg, json)?);
            if json {
                println!();
            }
        }
        Command::Export(args) => export(&args)?,
        Command::Play(args) => play(&args)?,
        Command::Train(args) => train_cmd(&args)?,
        Command::Eval(args) => eval_cmd(&args)?,
        Command::Plot(cmd) => println!("wrote {}", plot_cmd::run(&cmd)?.display()),
        Command::Bench(BenchCommand::Sim { robot, json }) => {
            let model = robot.load()?;
            print!("{}", bench::sim(&model, json)?);
            if json {
                println!();
            }
        }
    }
    Ok(())
}

/// The pretrained Go2 policy committed in the repository (what `gait train`
/// with the default preset produces).
fn pretrained() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../policies/go2/model.safetensors"
    ))
}

fn export(args: &ExportArgs) -> Result<()> {
    let (policy, info) = gait_learner::ActorCritic::load(&args.checkpoint)?;
    let mut task = match eval::trained_task(&args.checkpoint)? {
        Some(task) => task,
        None => gait_env::EnvConfig::preset("seed")?,
    };
    if let Some(dir) = &args.terrain {
        let (terrain, names) = if args.courses {
            let courses: Vec<_> = eval::COURSES.iter().map(|(_, c)| *c).collect();
            let names = eval::COURSES.iter().map(|(n, _)| n.to_string()).collect();
            (Terrain::courses(&courses, 0.1, args.seed), names)
        } else {
            (Terrain::generate(&task.ground.terrain), Vec::new())
        };
        return export_terrain(&terrain, &names, dir);
    }
    let onnx = args
        .onnx
        .as_ref()
        .expect("clap requires --onnx without --terrain");
    args.robot.check_trained(&task.robot, &args.checkpoint)?;
    let model = args.robot.model(&mut task.robot)?;
    let contract = gait_env::deploy::contract(&model, &task)?;
    if contract.policy.obs_dim != policy.num_obs() {
        anyhow::bail!(
            "{}: the policy reads {} observations, its task gives {}",
            args.checkpoint.display(),
            policy.num_obs(),
            contract.policy.obs_dim
        );
    }
    let contract_json = serde_json::to_string_pretty(&contract)?;
    let mut metadata = vec![
        ("checkpoint", args.checkpoint.display().to_string()),
        ("iteration", info.iteration.to_string()),
        (gait_env::deploy::METADATA_KEY, contract_json.clone()),
    ];
    // The trainer records the task's layout; pass it on to deployment.
    for (key, value) in &info.extra {
        metadata.push((key.as_str(), value.clone()));
    }
    let model = gait_learner::onnx::export_policy(&policy, &metadata);
    gait_learner::checkpoint::write_atomic(onnx, &model)
        .with_context(|| format!("cannot write {}", onnx.display()))?;
    let contract_path = deploy_path(onnx);
    gait_learner::checkpoint::write_atomic(&contract_path, contract_json.as_bytes())
        .with_context(|| format!("cannot write {}", contract_path.display()))?;
    println!(
        "wrote {} ({} bytes): obs [batch, {}] -> actions [batch, {}], iteration {}; deploy contract {}",
        onnx.display(),
        model.len(),
        policy.num_obs(),
        policy.num_actions(),
        info.iteration,
        contract_path.display()
    );
    Ok(())
}

/// `gait export --terrain`: the generated terrain as MuJoCo reads a height
/// field. MuJoCo's binary format is int32 rows, int32 columns, then the
/// float32 samples row by row, the first row at −y (as gait's); it
/// rescales the samples to [0, 1] × size[2] above the geom, so the geom
/// sits at the lowest sample and size[2] is the range. `courses` names the
/// tiles of a course terrain (none for a grid).
fn export_terrain(t: &Terrain, courses: &[String], dir: &std::path::Path) -> Result<()> {
    let f = &t.field;
    let (rows, cols) = (f.rows(), f.cols());
    let mut bin = Vec::with_capacity(8 + 4 * rows * cols);
    bin.extend_from_slice(&(rows as i32).to_le_bytes());
    bin.extend_from_slice(&(cols as i32).to_le_bytes());
    for h in f.heights() {
        bin.extend_from_slice(&h.to_le_bytes());
    }
    let [lo, hi] = f.range();
    let [x1, y1] = f.extent();
    let [x0, y0] = f.origin();
    let (rx, ry) = (0.5 * (x1 - x0), 0.5 * (y1 - y0));
    // A range of 0 (a flat field) would divide by zero in MuJoCo's rescaling.
    let top = (hi - lo).max(1e-6);
    let xml = format!(
        "<mujoco model=\"gait terrain\">\n  <asset>\n    <hfield name=\"gait_terrain\" file=\"terrain.bin\" size=\"{rx} {ry} {top} 1\"/>\n  </asset>\n  <worldbody>\n    <geom name=\"gait_terrain\" type=\"hfield\" hfield=\"gait_terrain\" pos=\"{} {} {lo}\"/>\n  </worldbody>\n</mujoco>\n",
        x0 + rx,
        y0 + ry
    );
    // Probe points for checking a reader: a grid over the field.
    let probes: Vec<[f64; 3]> = (0..400)
        .map(|k| {
            let (u, v) = ((k % 20) as f64 / 19.0, (k / 20) as f64 / 19.0);
            let (x, y) = (
                x0 + 0.013 + u * (x1 - x0 - 0.03),
                y0 + 0.017 + v * (y1 - y0 - 0.03),
            );
            [x, y, f.height(x, y)]
        })
        .collect();
    let tiles: Vec<serde_json::Value> = t
        .tiles
        .iter()
        .map(|tile| {
            serde_json::json!({
                "level": tile.level,
                "column": tile.column,
                "kind": tile.kind,
                "difficulty": tile.difficulty,
                "origin": tile.origin,
            })
        })
        .collect();
    let json = serde_json::json!({
        "rows": rows,
        "cols": cols,
        "spacing": f.spacing(),
        "origin": f.origin(),
        "range": [lo, hi],
        "config": t.config,
        "tiles": tiles,
        "courses": courses,
        "probes": probes,
    });
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    for (name, bytes) in [
        ("terrain.bin", bin),
        ("terrain.xml", xml.into_bytes()),
        (
            "terrain.json",
            serde_json::to_string_pretty(&json)?.into_bytes(),
        ),
    ] {
        let path = dir.join(name);
        gait_learner::checkpoint::write_atomic(&path, &bytes)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    println!(
        "wrote {}/terrain.{{bin,xml,json}}: {rows} × {cols} samples at {} m, heights {lo:.3} to {hi:.3} m, {} tiles",
        dir.display(),
        f.spacing(),
        t.tiles.len()
    );
    Ok(())
}

/// `policy.onnx` → `policy.deploy.json`, beside it.
fn deploy_path(onnx: &std::path::Path) -> PathBuf {
    onnx.with_extension("deploy.json")
}

fn play(args: &PlayArgs) -> Result<()> {
    use gait_viewer::{Policy, Server, Session, Source};
    let source = match &args.replay {
        Some(path) => Source::Replay(gait_viewer::Replay::open(path)?),
        None => {
            // A policy runs in the task it learned (armature, gains, control
            // rate), unless a task is asked for.
            let checkpoint = match (&args.checkpoint, &args.onnx, args.stand) {
                (Some(c), _, _) => Some(c.clone()),
                (None, None, false) => Some(pretrained()).filter(|p| p.is_file()),
                _ => None,
            };
            let trained = match &checkpoint {
                Some(c) if args.task.is_default() => eval::trained_task(c)?,
                _ => None,
            };
            let mut task = match trained {
                // At its nominal physics: the randomisation is for training.
                Some(task) => {
                    if let Some(c) = &checkpoint {
                        args.robot.check_trained(&task.robot, c)?;
                    }
                    task.nominal()
                }
                None => {
                    let robot = match args.robot.file()? {
                        Some(robot) => robot,
                        None => args.task.preset_robot()?.unwrap_or_else(RobotConfig::go2),
                    };
                    args.task.load(Some(robot))?
                }
            };
            let model = args.robot.model(&mut task.robot)?;
            let envs = args.envs.max(1);
            let ground = match &args.terrain {
                Some(spec) => Some(play_ground(spec, &mut task, envs)?),
                None => None,
            };
            let cfg = gait_viewer::play_config(task, envs);
            let policy = match (&checkpoint, &args.onnx) {
                (Some(c), _) => Some(Policy::from_checkpoint(c)?),
                (_, Some(o)) => Some(Policy::from_onnx(o)?),
                _ => None,
            };
            let session = match ground {
                None => Session::new(model, cfg, policy),
                Some((terrain, tiles)) => {
                    Session::with_terrain(model, cfg, policy, terrain).map(|mut s| {
                        s.place_on_tiles(&tiles);
                        s
                    })
                }
            }
            .context("cannot start the simulation")?;
            let record = args
                .record
                .as_deref()
                .map(gait_viewer::Recorder::create)
                .transpose()?;
            Source::Live {
                session: Box::new(session),
                record,
            }
        }
    };
    let server = Server::start(source, std::net::SocketAddr::new(args.bind, args.port))
        .with_context(|| format!("cannot serve on {}:{}", args.bind, args.port))?;
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, std::sync::atomic::Ordering::Relaxed))
            .context("cannot install the Ctrl-C handler")?;
    }
    let what = if args.replay.is_some() {
        "replaying"
    } else if args.checkpoint.is_some() || args.onnx.is_some() {
        "policy loaded"
    } else if !args.stand && pretrained().is_file() {
        "the pretrained Go2 policy (policies/go2/)"
    } else {
        "no policy: the robot stands under PD"
    };
    println!(
        "gait play: open http://{}/ ({what}; Ctrl-C to stop)",
        server.addr()
    );
    use std::io::Write as _;
    std::io::stdout().flush()?;
    server.run_until(&stop);
    Ok(())
}

/// `gait play --terrain SPEC`: the ground (`None`: the plane), with the
/// tile each robot starts on (none given: the task's own spread), and
/// `task.ground` set to match.
#[allow(clippy::type_complexity)]
fn play_ground(
    spec: &str,
    task: &mut gait_env::EnvConfig,
    envs: usize,
) -> Result<(Option<Terrain>, Vec<(usize, usize)>)> {
    use gait_env::config::GroundKind;
    use gait_env::terrain::TileKind;
    let (name, difficulty) = match spec.split_once(':') {
        Some((name, d)) => (name, Some(d)),
        None => (spec, None),
    };
    let kinds: Vec<&str> = TileKind::ALL.iter().map(|k| k.name()).collect();
    let usage = || {
        format!(
            "--terrain '{spec}': expected plane, grid, courses or a terrain type ({}) \
             with an optional difficulty from 0 to 1 (stairs_up:0.5)",
            kinds.join(", ")
        )
    };
    task.ground.kind = GroundKind::Terrain;
    let ground = match (name, difficulty) {
        ("plane", None) => {
            task.ground.kind = GroundKind::Plane;
            (None, Vec::new())
        }
        ("grid", None) => (Some(Terrain::generate(&task.ground.terrain)), Vec::new()),
        ("courses", None) => {
            let courses: Vec<_> = eval::COURSES.iter().map(|(_, c)| *c).collect();
            task.ground.spawn_jitter = 0.0;
            let tiles = (0..envs).map(|e| (0, e % courses.len())).collect();
            (Some(Terrain::courses(&courses, 0.1, task.seed)), tiles)
        }
        (name, d) => {
            let kind = TileKind::from_name(name).ok_or_else(|| anyhow::anyhow!(usage()))?;
            let d = match d {
                None => 0.5,
                Some(d) => d
                    .parse::<f64>()
                    .ok()
                    .filter(|d| (0.0..=1.0).contains(d))
                    .ok_or_else(|| {
                        anyhow::anyhow!(
                            "--terrain '{spec}': the difficulty is a number from 0 to 1 (stairs_up:0.5)"
                        )
                    })?,
            };
            let cfg = gait_env::terrain::TerrainConfig {
                levels: 3,
                columns: 3,
                border_m: 1.0,
                ..task.ground.terrain.clone()
            };
            // Robot 0 at the centre of the middle tile, the others each
            // on a tile of its own around it while there are tiles.
            task.ground.spawn_jitter = 0.0;
            let tiles = (0..envs).map(|e| ((1 + e) % 3, (1 + e / 3) % 3)).collect();
            (Some(Terrain::uniform(&cfg, kind, d)), tiles)
        }
    };
    Ok(ground)
}

fn train_cmd(args: &TrainArgs) -> Result<()> {
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || {
            if stop.swap(true, std::sync::atomic::Ordering::Relaxed) {
                eprintln!("second Ctrl-C: exiting without a checkpoint");
                std::process::exit(130);
            }
            eprintln!("Ctrl-C: saving a checkpoint after this iteration (again to quit now)");
        })
        .context("cannot install the Ctrl-C handler")?;
    }
    let mut trainer = match &args.resume {
        Some(run) => {
            let run = if run.as_os_str().is_empty() {
                train::latest_run()?
            } else if run.is_file() {
                run.parent().map(PathBuf::from).unwrap_or_default()
            } else {
                run.clone()
            };
            // A resumed run follows its own config.toml: settings given
            // beside --resume would be silently dropped, so they are refused.
            let ignored: Vec<&str> = [
                ("--config", args.config.is_some()),
                ("--set", !args.overrides.is_empty()),
                ("--envs", args.envs.is_some()),
                ("--seed", args.seed.is_some()),
                ("--run-dir", args.run_dir.is_some()),
            ]
            .into_iter()
            .filter_map(|(flag, given)| given.then_some(flag))
            .collect();
            if !ignored.is_empty() {
                anyhow::bail!(
                    "--resume goes on with {} as it is; {} do not apply to it (edit that file \
                     to change the rest of the run)",
                    run.join("config.toml").display(),
                    ignored.join(", ")
                );
            }
            if args.print_config {
                print!(
                    "{}",
                    train::TrainConfig::of_run(&run, args.iterations)?.to_toml()
                );
                return Ok(());
            }
            train::Trainer::resume(&args.robot.package_paths, run, args.iterations)?
        }
        None => {
            // A robot's own preset (`--preset a1`) trains that robot
            // unless --robot names another.
            let robot = match (args.robot.file()?, train::preset_robot(&args.preset)) {
                (Some(robot), _) => robot,
                (None, Some(name)) => RobotConfig::builtin(name)?,
                (None, None) => RobotConfig::go2(),
            };
            let mut cfg = train::TrainConfig::load(
                &args.preset,
                &robot,
                args.config.as_deref(),
                &args.overrides,
            )?;
            if let Some(n) = args.envs {
                cfg.env.num_envs = n;
            }
            if let Some(k) = args.iterations {
                cfg.run.iterations = k;
            }
            if let Some(seed) = args.seed {
                cfg.env.seed = seed;
                cfg.ppo.seed = seed;
            }
            if args.print_config {
                print!("{}", cfg.to_toml());
                return Ok(());
            }
            let dir = args
                .run_dir
                .clone()
                .unwrap_or_else(|| train::default_run_dir(&args.preset));
            // The run records the URDF's hash, so its checkpoints can tell
            // their robot from another.
            let model = args.robot.model(&mut cfg.env.robot)?;
            train::Trainer::new(&model, cfg, dir)?
        }
    };
    println!(
        "gait train: {} environments × {} steps per iteration, iterations {}..{}, run folder {}",
        trainer.env.num_envs(),
        trainer.cfg.ppo.steps_per_env,
        trainer.iteration,
        trainer.cfg.run.iterations,
        trainer.run_dir.display()
    );
    let last = train::run(&mut trainer, &stop)?;
    println!("checkpoint: {}", last.display());
    Ok(())
}

/// An eval report written as JSON to `path` (atomically), and printed:
/// the JSON itself with `--json`, else its table.
fn write_report(
    report: &impl serde::Serialize,
    table: &str,
    path: &Path,
    json: bool,
) -> Result<()> {
    let text = serde_json::to_string_pretty(report)?;
    gait_learner::checkpoint::write_atomic(path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))?;
    if json {
        println!("{text}");
    } else {
        print!("{table}");
        println!("wrote {}", path.display());
    }
    Ok(())
}

fn eval_cmd(args: &EvalArgs) -> Result<()> {
    let file = match &args.config {
        Some(path) => Some((
            path.display().to_string(),
            std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?,
        )),
        None => None,
    };
    let changes = eval::TaskChanges {
        file,
        overrides: args.overrides.clone(),
    };
    // The checkpoint's robot (a different --robot is refused).
    let mut trained = match eval::trained_task(&args.checkpoint)? {
        Some(task) => task,
        None => gait_env::EnvConfig::preset("seed")?,
    };
    args.robot.check_trained(&trained.robot, &args.checkpoint)?;
    let model = args.robot.model(&mut trained.robot)?;
    let out = args.out.clone().unwrap_or_else(|| {
        args.checkpoint
            .parent()
            .map(PathBuf::from)
            .unwrap_or_default()
    });
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let stem = args
        .checkpoint
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "policy".into());
    if let Some(episodes) = args.levels {
        let report = eval::evaluate_levels(
            &model,
            &args.checkpoint,
            args.envs,
            episodes,
            args.seed,
            args.as_trained,
            &changes,
        )?;
        let path = out.join(format!("eval_levels_{stem}.json"));
        return write_report(&report, &report.table(), &path, args.json);
    }
    if args.terrain {
        let report = eval::evaluate_terrain(
            &model,
            &args.checkpoint,
            args.envs,
            args.seed,
            eval::CourseWalk {
                spread_m: args.spread,
                speed: args.speed,
                heading_deg: args.heading,
                start_m: args.start_m,
            },
            &changes,
        )?;
        let mut name = format!("eval_terrain_{stem}");
        if args.speed != eval::COURSE_SPEED {
            name += &format!("_v{}", args.speed);
        }
        if args.heading != 0.0 {
            name += &format!("_h{}", args.heading);
        }
        if args.start_m != 0.0 {
            name += &format!("_s{}", args.start_m);
        }
        let path = out.join(name + ".json");
        return write_report(&report, &report.table(), &path, args.json);
    }
    let report = eval::evaluate(&model, &args.checkpoint, args.envs, args.seed, &changes)?;
    let json = serde_json::to_string_pretty(&report)?;
    let json_path = out.join(format!("eval_{stem}.json"));
    let png_path = out.join(format!("eval_{stem}_velocity.png"));
    gait_learner::checkpoint::write_atomic(&json_path, json.as_bytes())
        .with_context(|| format!("cannot write {}", json_path.display()))?;
    gait_learner::checkpoint::write_atomic(&png_path, &eval::velocity_plot(&report)?)
        .with_context(|| format!("cannot write {}", png_path.display()))?;
    if args.json {
        println!("{json}");
    } else {
        print!("{}", report.table());
        println!("wrote {} and {}", json_path.display(), png_path.display());
    }
    Ok(())
}
