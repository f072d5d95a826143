//! `catrobot._catrobot`: the cat robot env for Python, a thin PyO3 layer over
//! the `env` crate. The Gymnasium classes (`catrobot.CatRobotEnv`,
//! `catrobot.CatRobotVectorEnv`) are written in Python over these two types;
//! they check the actions' shape and dtype, this layer everything the Rust
//! env checks (finite actions, configs), as `ValueError`s naming the field.
//!
//! * `Env`: one [`CatEnv`]; `reset(seed)`, `step(action)`.
//! * `VecEnv`: the Rust [`cat_env::VecEnv`] (same-step autoreset); its
//!   `step` releases the GIL while the rayon pool steps every env.
//!
//! Configs come in as Python dicts of the Rust structs' serde field names,
//! laid over their defaults (`overlay`), so the names are the docs' names.

use cat_env::dynamics::BODY_NAMES;
use cat_env::{
    ActionMode, CatEnv, EnvConfig, EnvError, EpisodeOutcome, LandingConfig, LandingReport, Preset,
    RewardConfig, RobotModel, Space, ACT_DIM, ACT_NAMES, OBS_DIM, OBS_NAMES,
};
use numpy::{
    PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyString};

/// The most environments one `VecEnv` may hold.
const MAX_ENVS: usize = 65_536;
/// The most threads one `VecEnv` may start.
const MAX_THREADS: usize = 256;

/// `action`'s values, copied while the GIL is held: no other Python thread
/// can change them while Rust steps. A misaligned or non-contiguous array
/// is refused (the Python classes pass an aligned, C-contiguous copy).
fn copied<D: numpy::ndarray::Dimension>(
    action: &numpy::PyReadonlyArray<'_, f32, D>,
) -> PyResult<Vec<f32>> {
    let aligned = (action.data() as usize).is_multiple_of(std::mem::align_of::<f32>());
    if !aligned || !action.is_c_contiguous() {
        return Err(PyValueError::new_err(
            "actions must be an aligned, C-contiguous float32 array",
        ));
    }
    Ok(action.as_slice()?.to_vec())
}

/// A Rust error as a Python exception: the caller's mistakes (an action, a
/// config) are `ValueError`s, anything else a `RuntimeError`.
fn to_py(e: EnvError) -> PyErr {
    match e {
        EnvError::NonFiniteAction { .. }
        | EnvError::Config(_)
        | EnvError::Randomization(_)
        | EnvError::EpisodeOver
        | EnvError::NotReset => PyValueError::new_err(e.to_string()),
        _ => PyRuntimeError::new_err(e.to_string()),
    }
}

/// `T::default()` with the entries of `dict` laid over it, each checked
/// against the default's field: an unknown name, a non-finite number, a
/// boolean where a number goes and the like are refused by name, as `what[name]`.
fn overlay<T>(what: &str, dict: Option<&Bound<'_, PyDict>>, default: T) -> PyResult<T>
where
    T: serde::Serialize + serde::de::DeserializeOwned,
{
    let mut value = serde_json::to_value(&default).expect("configs serialise");
    let Some(dict) = dict else {
        return Ok(default);
    };
    let fields = value.as_object_mut().expect("configs are structs");
    for (k, v) in dict.iter() {
        let key: String = k
            .extract()
            .map_err(|_| PyValueError::new_err(format!("{what}: keys must be strings, got {k}")))?;
        let Some(slot) = fields.get_mut(&key) else {
            let mut known: Vec<&String> = fields.keys().collect();
            known.sort();
            return Err(PyValueError::new_err(format!(
                "{what}[{key:?}]: no such field (known: {})",
                known
                    .iter()
                    .map(|s| s.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        };
        let bad = |expected: &str| {
            PyValueError::new_err(format!("{what}[{key:?}] must be {expected}, got {v}"))
        };
        *slot = match slot {
            serde_json::Value::Bool(_) => {
                if !v.is_instance_of::<PyBool>() {
                    return Err(bad("a bool"));
                }
                serde_json::Value::Bool(v.extract()?)
            }
            serde_json::Value::String(_) => {
                if !v.is_instance_of::<PyString>() {
                    return Err(bad("a string"));
                }
                serde_json::Value::String(v.extract()?)
            }
            // Python and numpy numbers alike (`__index__`, `__float__`).
            serde_json::Value::Number(n) if n.is_u64() && !n.is_f64() => {
                if v.is_instance_of::<PyBool>() || v.is_instance_of::<PyFloat>() {
                    return Err(bad("a whole number"));
                }
                let x: u64 = v.extract().map_err(|_| bad("a whole number ≥ 0"))?;
                serde_json::Value::from(x)
            }
            serde_json::Value::Number(_) => {
                if v.is_instance_of::<PyBool>() || v.is_instance_of::<PyString>() {
                    return Err(bad("a number"));
                }
                let x: f64 = v.extract().map_err(|_| bad("a number"))?;
                match serde_json::Number::from_f64(x) {
                    Some(n) => serde_json::Value::Number(n),
                    None => return Err(bad("a finite number")),
                }
            }
            _ => return Err(bad("(a field that cannot be set from Python)")),
        };
    }
    serde_json::from_value(value).map_err(|e| PyValueError::new_err(format!("{what}: {e}")))
}

/// The env config of the Python constructors' arguments.
fn env_config(
    preset: &str,
    action_mode: &str,
    reward: Option<&Bound<'_, PyDict>>,
    landing: Option<&Bound<'_, PyDict>>,
    use_landing: bool,
) -> PyResult<EnvConfig> {
    let preset = match preset {
        "paper" => Preset::Paper,
        "robust" => Preset::Robust,
        p => {
            return Err(PyValueError::new_err(format!(
                "preset must be \"paper\" or \"robust\", got {p:?}"
            )))
        }
    };
    let action_mode = match action_mode {
        "normalized" => ActionMode::Normalized,
        "servo_rates" => ActionMode::ServoRates,
        m => {
            return Err(PyValueError::new_err(format!(
                "action_mode must be \"normalized\" or \"servo_rates\", got {m:?}"
            )))
        }
    };
    let mut cfg = EnvConfig::for_preset(preset, RobotModel::paper(), action_mode);
    cfg.reward = overlay("reward", reward, RewardConfig::default())?;
    if use_landing {
        let l: LandingConfig = overlay("landing", landing, LandingConfig::default())?;
        l.validate()
            .map_err(|e| PyValueError::new_err(format!("landing: {e}")))?;
        cfg.landing = Some(l);
    }
    Ok(cfg)
}

/// A space as (low, high, names).
type SpaceParts = (Vec<f32>, Vec<f32>, Vec<&'static str>);

fn spaces(env: &CatEnv) -> (SpaceParts, SpaceParts) {
    let parts = |s: Space| (s.low, s.high, s.names);
    (parts(env.observation_space()), parts(env.action_space()))
}

/// The outcome of an episode as the `info` of its last step, in the names
/// of `policies eval --json`.
fn outcome_dict<'py>(py: Python<'py>, o: &EpisodeOutcome) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("flip_deg", o.flip_deg)?;
    d.set_item("tilt_front_deg", o.tilt_front_deg)?;
    d.set_item("tilt_back_deg", o.tilt_back_deg)?;
    d.set_item("energy_j", o.energy.total_j())?;
    d.set_item("w1_j", o.energy.w1_j())?;
    d.set_item("w2_j", o.energy.w2_j())?;
    d.set_item("w7_j", o.energy.w7_j())?;
    d.set_item("landing_ready", o.landing_ready)?;
    d.set_item("success", o.success)?;
    d.set_item("touchdown_s", o.touchdown_s)?;
    d.set_item("first_contact", o.first_contact.map(|b| BODY_NAMES[b]))?;
    d.set_item("episode_return", o.episode_return)?;
    d.set_item("episode_length", o.length)?;
    if let Some(l) = &o.landing {
        d.set_item("landing", landing_dict(py, l)?)?;
    }
    Ok(d)
}

fn landing_dict<'py>(py: Python<'py>, l: &LandingReport) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("on_feet", l.on_feet)?;
    d.set_item("at_rest", l.at_rest)?;
    d.set_item("rest_tilt_front_deg", l.rest_tilt_front_deg)?;
    d.set_item("rest_tilt_back_deg", l.rest_tilt_back_deg)?;
    d.set_item("peak_force_n", l.peak_force_n)?;
    d.set_item("energy_after_touchdown_j", l.energy_after_touchdown_j)?;
    d.set_item("kinetic_energy_end_j", l.kinetic_energy_end_j)?;
    d.set_item("duration_s", l.duration_s)?;
    d.set_item("diverged_at_s", l.diverged_at_s)?;
    Ok(d)
}

/// What `Env.step` returns: (obs, reward, terminated, truncated, info).
type StepOut<'py> = (
    Bound<'py, PyArray1<f32>>,
    f64,
    bool,
    bool,
    Bound<'py, PyDict>,
);

/// What `VecEnv.step` returns: (obs, rewards, terminated, truncated, ended,
/// final_obs, final_infos).
type VecStepOut<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Vec<usize>,
    Bound<'py, PyArray2<f32>>,
    Vec<Bound<'py, PyDict>>,
);

/// One robot: `catrobot.CatRobotEnv`'s engine.
#[pyclass(module = "catrobot._catrobot")]
struct Env {
    env: CatEnv,
}

#[pymethods]
impl Env {
    #[new]
    #[pyo3(signature = (preset = "paper", action_mode = "normalized", reward = None, landing = None, use_landing = false))]
    fn new(
        preset: &str,
        action_mode: &str,
        reward: Option<&Bound<'_, PyDict>>,
        landing: Option<&Bound<'_, PyDict>>,
        use_landing: bool,
    ) -> PyResult<Self> {
        let cfg = env_config(preset, action_mode, reward, landing, use_landing)?;
        Ok(Env {
            env: CatEnv::new(cfg).map_err(to_py)?,
        })
    }

    /// The observation and action spaces, each as (low, high, names).
    fn spaces(&self) -> (SpaceParts, SpaceParts) {
        spaces(&self.env)
    }

    /// Start an episode: (obs, info). `seed` restarts the env's random
    /// stream; None continues it.
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyDict>)> {
        let (obs, info) = self.env.reset(seed).map_err(to_py)?;
        let d = PyDict::new(py);
        let r = &info.release;
        let (roll, pitch, yaw) = r.attitude.euler_angles();
        d.set_item("release_roll_deg", roll.to_degrees())?;
        d.set_item("release_pitch_deg", pitch.to_degrees())?;
        d.set_item("release_yaw_deg", yaw.to_degrees())?;
        d.set_item("release_spin_rad_s", r.spin_rad_s.as_slice().to_vec())?;
        d.set_item("release_height_m", r.com_height_m)?;
        Ok((PyArray1::from_slice(py, &obs), d))
    }

    /// The robot now, from the fixed camera: a height × width × 3 uint8 image.
    #[pyo3(signature = (width = 480, height = 600))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        width: usize,
        height: usize,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        image(py, &self.env, width, height)
    }

    /// One control step: (obs, reward, terminated, truncated, info), the
    /// outcome in `info` on the last step. A non-finite action is a
    /// `ValueError` and leaves the state as it was.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f32>,
    ) -> PyResult<StepOut<'py>> {
        let a: [f32; ACT_DIM] = copied(&action)?
            .try_into()
            .map_err(|_| PyValueError::new_err(format!("action must have shape ({ACT_DIM},)")))?;
        let s = self.env.step(&a).map_err(to_py)?;
        let info = match &s.info.outcome {
            Some(o) => outcome_dict(py, o)?,
            None => PyDict::new(py),
        };
        Ok((
            PyArray1::from_slice(py, &s.obs),
            s.reward,
            s.terminated,
            s.truncated,
            info,
        ))
    }
}

/// N robots stepped in parallel: `catrobot.CatRobotVectorEnv`'s engine.
#[pyclass(module = "catrobot._catrobot")]
struct VecEnv {
    inner: cat_env::VecEnv,
}

#[pymethods]
impl VecEnv {
    #[new]
    #[pyo3(signature = (num_envs, preset = "paper", action_mode = "normalized", reward = None, landing = None, use_landing = false, threads = None))]
    fn new(
        num_envs: usize,
        preset: &str,
        action_mode: &str,
        reward: Option<&Bound<'_, PyDict>>,
        landing: Option<&Bound<'_, PyDict>>,
        use_landing: bool,
        threads: Option<usize>,
    ) -> PyResult<Self> {
        if !(1..=MAX_ENVS).contains(&num_envs) {
            return Err(PyValueError::new_err(format!(
                "num_envs must be in [1, {MAX_ENVS}], got {num_envs}"
            )));
        }
        if let Some(t) = threads.filter(|t| !(1..=MAX_THREADS).contains(t)) {
            return Err(PyValueError::new_err(format!(
                "threads must be in [1, {MAX_THREADS}], got {t}"
            )));
        }
        let cfg = env_config(preset, action_mode, reward, landing, use_landing)?;
        let threads = threads.unwrap_or_else(|| {
            std::thread::available_parallelism().map_or(1, |n| n.get().min(num_envs))
        });
        Ok(VecEnv {
            inner: cat_env::VecEnv::new(cfg, num_envs, threads, 0).map_err(to_py)?,
        })
    }

    /// One env's observation and action spaces, each as (low, high, names).
    fn spaces(&self) -> (SpaceParts, SpaceParts) {
        spaces(&self.inner.envs()[0])
    }

    /// Reset every env, env i from `seeds[i]` (None: each continues its own
    /// random stream). Returns the observations, N × OBS_DIM.
    #[pyo3(signature = (seeds = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Option<Vec<u64>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let inner = &mut self.inner;
        py.detach(|| inner.reset(seeds.as_deref())).map_err(to_py)?;
        obs_array(py, &self.inner.obs)
    }

    /// Env `index` now, from the fixed camera: a height × width × 3 uint8 image.
    #[pyo3(signature = (index, width = 480, height = 600))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        index: usize,
        width: usize,
        height: usize,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let env = self.inner.envs().get(index).ok_or_else(|| {
            PyValueError::new_err(format!(
                "index {index} is past the {} envs",
                self.inner.num_envs()
            ))
        })?;
        image(py, env, width, height)
    }

    /// Step every env with `actions` (N × ACT_DIM float32), the GIL released.
    /// Returns (obs, rewards, terminated, truncated, ended, final_obs,
    /// final_infos): `ended` the indices of the envs whose episode ended this
    /// step (already reset: same-step autoreset), with their last
    /// observations and outcomes in that order.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<VecStepOut<'py>> {
        let n = self.inner.num_envs();
        if actions.shape() != [n, ACT_DIM] {
            return Err(PyValueError::new_err(format!(
                "actions must have shape ({n}, {ACT_DIM}), got {:?}",
                actions.shape()
            )));
        }
        let a = copied(&actions)?;
        let inner = &mut self.inner;
        py.detach(|| inner.step(&a)).map_err(to_py)?;
        let v = &self.inner;
        let ended: Vec<usize> = (0..n)
            .filter(|&i| v.terminated[i] || v.truncated[i])
            .collect();
        let mut final_obs = Vec::with_capacity(ended.len() * OBS_DIM);
        let mut final_infos = Vec::with_capacity(ended.len());
        for &i in &ended {
            final_obs.extend_from_slice(&v.final_obs[i * OBS_DIM..(i + 1) * OBS_DIM]);
            let o = v.final_outcome[i]
                .as_ref()
                .expect("an ended episode has an outcome");
            final_infos.push(outcome_dict(py, o)?);
        }
        Ok((
            obs_array(py, &v.obs)?,
            PyArray1::from_slice(py, &v.rewards),
            PyArray1::from_slice(py, &v.terminated),
            PyArray1::from_slice(py, &v.truncated),
            ended,
            obs_array(py, &final_obs)?,
            final_infos,
        ))
    }
}

fn image<'py>(
    py: Python<'py>,
    env: &CatEnv,
    width: usize,
    height: usize,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    if !(1..=4096).contains(&width) || !(1..=4096).contains(&height) {
        return Err(PyValueError::new_err(format!(
            "width and height must be in 1..=4096, got {width} × {height}"
        )));
    }
    let rgb = py.detach(|| env.render(width, height));
    PyArray1::from_vec(py, rgb).reshape([height, width, 3])
}

fn obs_array<'py>(py: Python<'py>, flat: &[f32]) -> PyResult<Bound<'py, PyArray2<f32>>> {
    PyArray1::from_slice(py, flat).reshape([flat.len() / OBS_DIM, OBS_DIM])
}

/// The description config of the Python functions: the defaults, with the
/// yoke mass and the servos' stall torque given.
fn description_config(
    yoke_mass_kg: Option<f64>,
    stall_torque_nm: Option<f64>,
) -> cat_env::description::DescriptionConfig {
    let mut cfg = cat_env::description::DescriptionConfig::default();
    if let Some(y) = yoke_mass_kg {
        cfg.landing.yoke_mass_kg = y;
    }
    if let Some(t) = stall_torque_nm {
        cfg.landing.stall_torque_nm = t;
    }
    cfg
}

/// Which code wrote a description.
fn description_provenance(function: &str) -> String {
    format!(
        "written by the catrobot Python package {} ({function}), the robot of docs/model.md",
        env!("CARGO_PKG_VERSION")
    )
}

/// The paper robot, or with `gear` the robot with `docs/model.md`'s default
/// landing gear (`models/gear.toml`).
fn description_model(gear: bool) -> RobotModel {
    if gear {
        RobotModel::with_gear()
    } else {
        RobotModel::paper()
    }
}

/// The robot as MJCF text (`cat_env::description::mjcf`): the paper robot
/// (with `gear`, on the default landing gear's sprung feet), its yokes at
/// `yoke_mass_kg` each (the landing's 52 g by default), its servos' stall
/// torque `stall_torque_nm` at the servo shaft (1 N m).
#[pyfunction]
#[pyo3(signature = (yoke_mass_kg = None, stall_torque_nm = None, gear = false))]
fn mjcf(yoke_mass_kg: Option<f64>, stall_torque_nm: Option<f64>, gear: bool) -> PyResult<String> {
    let cfg = description_config(yoke_mass_kg, stall_torque_nm);
    let provenance = description_provenance("catrobot.mjcf");
    cat_env::description::mjcf(&description_model(gear), &cfg, &provenance)
        .map_err(|e| PyValueError::new_err(e.to_string()))
}

/// The robot as URDF text (`cat_env::description::urdf`), as [`mjcf`];
/// URDF has no springs, so `gear` is refused.
#[pyfunction]
#[pyo3(signature = (yoke_mass_kg = None, stall_torque_nm = None, gear = false))]
fn urdf(yoke_mass_kg: Option<f64>, stall_torque_nm: Option<f64>, gear: bool) -> PyResult<String> {
    let cfg = description_config(yoke_mass_kg, stall_torque_nm);
    let provenance = description_provenance("catrobot.urdf");
    cat_env::description::urdf(&description_model(gear), &cfg, &provenance)
        .map_err(|e| PyValueError::new_err(e.to_string()))
}

/// The paper robot's (with `gear`, the geared robot's, feet on their stops)
/// total mass (kg), centre of mass (m, 3) and inertia about it (kg m²,
/// 3 × 3) at shape `q` (q2, q3, q5, q7, q9, rad), in the front torso's
/// frame, the yokes at `yoke_mass_kg` each at the waist.
#[pyfunction]
#[pyo3(signature = (q, yoke_mass_kg, gear = false))]
fn mass_properties(q: [f64; 5], yoke_mass_kg: f64, gear: bool) -> (f64, Vec<f64>, Vec<Vec<f64>>) {
    let (m, com, inertia) =
        cat_env::description::mass_properties(&description_model(gear), q, yoke_mass_kg);
    let rows = (0..3)
        .map(|i| (0..3).map(|j| inertia[(i, j)]).collect())
        .collect();
    (m, com.iter().copied().collect(), rows)
}

/// The joint angles at each sample time, the front half's rotation at
/// release, and the exact flip angle.
type TableFlight = (Vec<[f64; 5]>, Vec<Vec<f64>>, f64);

/// A servo table (`table_times` s, `table_rates` rad/s at the servo side,
/// one row of five per time) flown exactly in free fall from the model's
/// release: the joint angles (rad) at each of `times` (s, increasing, in
/// [0, 10]), the front half's rotation at release (world from body, 3 × 3),
/// and the exact flip angle at the last time (degrees, `docs/model.md`).
/// For checking other engines' flights against this one.
#[pyfunction]
fn table_flight(
    table_times: Vec<f64>,
    table_rates: Vec<[f64; 5]>,
    times: Vec<f64>,
) -> PyResult<TableFlight> {
    use cat_env::flight::{Flight, FlightConfig, Release};
    if times.windows(2).any(|w| w[1] <= w[0]) || times.iter().any(|t| !(0.0..=10.0).contains(t)) {
        return Err(PyValueError::new_err(
            "times must increase, each in [0, 10] s",
        ));
    }
    let Some(&t_end) = times.last() else {
        return Err(PyValueError::new_err("times must not be empty"));
    };
    if table_times.len() != table_rates.len() {
        return Err(PyValueError::new_err(format!(
            "table: {} times but {} rows of rates",
            table_times.len(),
            table_rates.len()
        )));
    }
    let table = cat_env::ServoTable::new(table_times, table_rates)
        .map_err(|e| PyValueError::new_err(format!("table: {e}")))?;
    let (model, release) = (RobotModel::paper(), Release::paper());
    let cfg = FlightConfig {
        ground: false,
        ..FlightConfig::default()
    };
    let err = |e: cat_env::FlightError| PyRuntimeError::new_err(e.to_string());
    let mut flight = Flight::new(&model, &release, cfg).map_err(err)?;
    let rot = flight.body_rotation(cat_env::dynamics::FRONT);
    let rot = (0..3)
        .map(|i| (0..3).map(|j| rot[(i, j)]).collect())
        .collect();
    let mut q = Vec::with_capacity(times.len());
    for &t in &times {
        cat_env::table::drive_table(&mut flight, &table, t).map_err(err)?;
        q.push(flight.joint_angles());
    }
    let ending = cat_env::table::Ending::FreeFall { time_s: t_end };
    let (exact, _) = cat_env::table::fly_table(&model, &release, &table, ending, 1e-4)
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok((q, rot, exact.flip_deg))
}

#[pymodule]
fn _catrobot(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(table_flight, m)?)?;
    m.add_function(wrap_pyfunction!(mjcf, m)?)?;
    m.add_function(wrap_pyfunction!(urdf, m)?)?;
    m.add_function(wrap_pyfunction!(mass_properties, m)?)?;
    m.add_class::<Env>()?;
    m.add_class::<VecEnv>()?;
    m.add("OBS_NAMES", OBS_NAMES.to_vec())?;
    m.add("ACT_NAMES", ACT_NAMES.to_vec())?;
    m.add("OBS_DIM", OBS_DIM)?;
    m.add("ACT_DIM", ACT_DIM)?;
    Ok(())
}
