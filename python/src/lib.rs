//! `concord._concord`: the PyO3 layer of the Python package. It only converts: numpy arrays
//! and names in, the `concord` crate's results out as numpy arrays and JSON. DataFrame
//! handling (pandas, polars, pyarrow) lives in the Python package (`python/concord`).
//!
//! Every long call releases the GIL; progress goes to an optional Python callable
//! `callback(task, done, total)`, re-attaching only to call it.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Mutex;

use concord::{
    ActionDim, ActionSpace, CleanParams, Cleaner, Cleaning, ColumnUse, Columns, ConflictParams,
    Dataset, Matrix, OptionalColumn, Progress, ReadOptions, Silent, Table, table_roles,
};
use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

// Registered as `concord.InputError` (the package re-exports both): the name pickle looks a
// class up by, so an error raised in another process (multiprocessing, a Ray worker) comes
// back as itself.
create_exception!(
    concord,
    InputError,
    PyValueError,
    "Bad input data or settings; the message names the column and row (as the CLI's)."
);
create_exception!(
    concord,
    ConcordError,
    PyRuntimeError,
    "A pipeline step failed on valid input."
);

fn to_py(e: concord::Error) -> PyErr {
    if e.is_input() {
        InputError::new_err(e.to_string())
    } else {
        ConcordError::new_err(e.to_string())
    }
}

fn input_error(e: impl std::fmt::Display) -> PyErr {
    InputError::new_err(e.to_string())
}

/// Forwards progress to a Python callable, at most about a hundred calls per task.
struct Callback {
    callback: Py<PyAny>,
    state: Mutex<TaskState>,
}

#[derive(Default)]
struct TaskState {
    task: String,
    total: u64,
    done: u64,
    reported: u64,
}

impl Callback {
    fn report(&self, task: &str, done: u64, total: u64) {
        Python::attach(|py| {
            // A failing callback must not abort the computation; Python sees the error as
            // an unraisable exception, as it does for a failing `__del__`.
            if let Err(e) = self.callback.call1(py, (task, done, total)) {
                e.write_unraisable(py, None);
            }
        });
    }
}

impl Progress for Callback {
    fn start(&self, task: &str, total: u64) {
        if let Ok(mut s) = self.state.lock() {
            *s = TaskState {
                task: task.to_owned(),
                total,
                ..TaskState::default()
            };
        }
        self.report(task, 0, total);
    }

    fn advance(&self, done: u64) {
        let due = self.state.lock().ok().and_then(|mut s| {
            s.done = s.done.saturating_add(done);
            let step = (s.total / 100).max(1);
            (s.done >= s.reported.saturating_add(step) || s.done >= s.total).then(|| {
                s.reported = s.done;
                (s.task.clone(), s.done.min(s.total), s.total)
            })
        });
        if let Some((task, done, total)) = due {
            self.report(&task, done, total);
        }
    }
}

/// The progress sink for an optional callable.
fn sink(callback: Option<Py<PyAny>>) -> Box<dyn Progress + Send> {
    match callback {
        None => Box::new(Silent),
        Some(callback) => Box::new(Callback {
            callback,
            state: Mutex::new(TaskState::default()),
        }),
    }
}

fn matrix(array: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Matrix> {
    let [rows, cols] = [array.shape()[0], array.shape()[1]];
    let values = array
        .as_slice()
        .map_err(|_| input_error(format!("{what}: expected a C-contiguous float64 array")))?;
    Matrix::new(rows, cols, values.to_vec()).map_err(input_error)
}

/// Action kinds by column name: `discrete` levels and `continuous` `(low, high)` ranges.
fn action_dims(
    discrete: HashMap<String, Vec<f64>>,
    continuous: HashMap<String, (f64, f64)>,
) -> PyResult<Vec<(String, ActionDim)>> {
    let mut dims = Vec::new();
    for (name, levels) in discrete {
        let dim = ActionDim::discrete(levels)
            .map_err(|e| input_error(format!("discrete['{name}']: {e}")))?;
        dims.push((name, dim));
    }
    for (name, (low, high)) in continuous {
        let dim = ActionDim::continuous(low, high)
            .map_err(|e| input_error(format!("continuous['{name}']: {e}")))?;
        dims.push((name, dim));
    }
    dims.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(dims)
}

/// The columns of one call, as the Python layer passes them.
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct Arrays<'py> {
    states: PyReadonlyArray2<'py, f64>,
    actions: PyReadonlyArray2<'py, f64>,
    state_names: Vec<String>,
    action_names: Vec<String>,
    trajectory: Option<PyReadonlyArray1<'py, u32>>,
    step: Option<PyReadonlyArray1<'py, u32>>,
    group: Option<PyReadonlyArray1<'py, u32>>,
}

impl Arrays<'_> {
    fn table(&self, action_dims: Vec<(String, ActionDim)>) -> PyResult<Table> {
        let ids = |a: &Option<PyReadonlyArray1<'_, u32>>| -> PyResult<Option<Vec<u32>>> {
            a.as_ref()
                .map(|a| Ok(a.as_slice().map_err(input_error)?.to_vec()))
                .transpose()
        };
        Ok(Table {
            states: matrix(&self.states, "states")?,
            actions: matrix(&self.actions, "actions")?,
            state_names: self.state_names.clone(),
            action_names: self.action_names.clone(),
            trajectory: ids(&self.trajectory)?,
            step: ids(&self.step)?,
            group: ids(&self.group)?,
            action_dims,
        })
    }
}

fn params(json: &str) -> PyResult<Cleaner> {
    let params: CleanParams =
        serde_json::from_str(json).map_err(|e| input_error(format!("settings: {e}")))?;
    params.check().map_err(|e| to_py(e.into()))
}

/// A dataset as a dict of numpy arrays and names (what `concord.read` turns into a frame).
fn dataset_dict<'py>(py: Python<'py>, data: &Dataset) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("states", matrix_array(py, data.states())?)?;
    out.set_item("actions", matrix_array(py, data.actions())?)?;
    out.set_item("state_names", data.state_names().to_vec())?;
    out.set_item("action_names", data.action_names().to_vec())?;
    out.set_item("trajectory", PyArray1::from_slice(py, data.trajectory()))?;
    out.set_item("step", PyArray1::from_slice(py, data.step()))?;
    out.set_item("group", PyArray1::from_slice(py, data.group()))?;
    out.set_item("row", row_ids(py, data))?;
    out.set_item("action_space", action_space_json(data.action_space()))?;
    Ok(out)
}

fn row_ids<'py>(py: Python<'py>, data: &Dataset) -> Bound<'py, PyArray1<u64>> {
    PyArray1::from_vec(py, data.original_row().iter().map(|&r| r as u64).collect())
}

fn action_space_json(space: &ActionSpace) -> String {
    // An action space is finite numbers and tags.
    serde_json::to_string(space).expect("an action space serialises")
}

fn matrix_array<'py>(py: Python<'py>, m: &Matrix) -> PyResult<Bound<'py, PyArray2<f64>>> {
    PyArray1::from_slice(py, m.as_slice()).reshape([m.rows(), m.cols()])
}

/// Reads a dataset file (every format Concord reads), with the CLI's column options.
// Each argument is a keyword of the Python function.
#[allow(clippy::too_many_arguments)]
#[pyfunction]
#[pyo3(signature = (path, states=None, actions=None, trajectory=None, step=None, group=None, discrete=HashMap::new(), continuous=HashMap::new()))]
fn read<'py>(
    py: Python<'py>,
    path: PathBuf,
    states: Option<Vec<String>>,
    actions: Option<Vec<String>>,
    trajectory: Option<String>,
    step: Option<String>,
    group: Option<String>,
    discrete: HashMap<String, Vec<f64>>,
    continuous: HashMap<String, (f64, f64)>,
) -> PyResult<Bound<'py, PyDict>> {
    let options = ReadOptions {
        action_dims: action_dims(discrete, continuous)?,
        ..role_options(states, actions, trajectory, step, group)
    };
    let data = py
        .detach(|| concord::read(&path, &options))
        .map_err(|e| to_py(e.into()))?;
    dataset_dict(py, &data)
}

/// The column choices of one call, as the command line's flags give them.
fn role_options(
    states: Option<Vec<String>>,
    actions: Option<Vec<String>>,
    trajectory: Option<String>,
    step: Option<String>,
    group: Option<String>,
) -> ReadOptions {
    ReadOptions {
        states: columns(states),
        actions: columns(actions),
        trajectory: optional_column(trajectory),
        step: optional_column(step),
        group: optional_column(group),
        ..ReadOptions::default()
    }
}

/// Every column's `(name, role, reason)`, and the guesses to warn about.
type Roles = (Vec<(String, &'static str, String)>, Vec<String>);

/// The role of every column of a table (its names, and whether each is numeric), decided
/// as for a file: `[(name, role, reason)]` in column order, and the guesses to warn about.
#[pyfunction]
#[pyo3(signature = (names, numeric, states=None, actions=None, trajectory=None, step=None, group=None))]
fn roles(
    names: Vec<String>,
    numeric: Vec<bool>,
    states: Option<Vec<String>>,
    actions: Option<Vec<String>>,
    trajectory: Option<String>,
    step: Option<String>,
    group: Option<String>,
) -> PyResult<Roles> {
    let options = role_options(states, actions, trajectory, step, group);
    let (roles, warnings) = table_roles(
        std::path::Path::new("the table"),
        &names,
        &numeric,
        &options,
    )
    .map_err(|e| to_py(e.into()))?;
    let roles = roles
        .into_iter()
        .map(|r| {
            let role = match r.used_as {
                ColumnUse::State => "state",
                ColumnUse::Action => "action",
                ColumnUse::Trajectory => "trajectory",
                ColumnUse::Step => "step",
                ColumnUse::Group => "group",
                ColumnUse::Unused => "unused",
            };
            (r.name, role, r.reason)
        })
        .collect();
    Ok((roles, warnings))
}

/// `None`: automatic; one name ending in `*`: a prefix; else the names.
fn columns(names: Option<Vec<String>>) -> Columns {
    match names {
        None => Columns::Auto,
        Some(names) => match names.as_slice() {
            [one] if one.ends_with('*') => Columns::Prefix(one.trim_end_matches('*').to_owned()),
            _ => Columns::Names(names),
        },
    }
}

/// `None`: automatic; `""`: no such column; else the name.
fn optional_column(name: Option<String>) -> OptionalColumn {
    match name {
        None => OptionalColumn::Auto,
        Some(n) if n.is_empty() => OptionalColumn::Absent,
        Some(n) => OptionalColumn::Named(n),
    }
}

/// A cleaning's results as numpy arrays and JSON.
fn cleaning_dict<'py>(py: Python<'py>, cleaning: &Cleaning) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("actions", matrix_array(py, cleaning.data.actions())?)?;
    out.set_item("report_json", cleaning.report_view().to_json())?;
    let conflicts = cleaning.row_conflicts();
    out.set_item("row", row_ids(py, &cleaning.data))?;
    out.set_item(
        "trajectory",
        PyArray1::from_slice(py, &conflicts.trajectory),
    )?;
    out.set_item("step", PyArray1::from_slice(py, &conflicts.step))?;
    out.set_item("channels", conflicts.channels.clone())?;
    out.set_item("score", matrix_array(py, &conflicts.score)?)?;
    out.set_item(
        "is_conflict",
        PyArray1::from_slice(py, &conflicts.is_conflict),
    )?;
    // -1 for rows in no class: the Python layer turns it into a missing value.
    let classes: Vec<f64> = (0..conflicts.row.len())
        .flat_map(|i| conflicts.class.iter().map(move |c| c[i]))
        .map(|c| c.map_or(-1.0, |c| c as f64))
        .collect();
    let class =
        Matrix::new(conflicts.row.len(), conflicts.class.len(), classes).map_err(input_error)?;
    out.set_item("class", matrix_array(py, &class)?)?;
    let changes = &cleaning.report.changes;
    let change = PyDict::new(py);
    change.set_item(
        "position",
        changes.iter().map(|c| c.row).collect::<Vec<_>>(),
    )?;
    change.set_item(
        "dimension",
        changes.iter().map(|c| c.name.clone()).collect::<Vec<_>>(),
    )?;
    change.set_item("old", changes.iter().map(|c| c.old).collect::<Vec<_>>())?;
    change.set_item("new", changes.iter().map(|c| c.new).collect::<Vec<_>>())?;
    change.set_item("class", changes.iter().map(|c| c.class).collect::<Vec<_>>())?;
    out.set_item("changes", change)?;
    out.set_item(
        "passes",
        cleaning
            .passes
            .iter()
            .map(|d| d.as_secs_f64())
            .collect::<Vec<_>>(),
    )?;
    Ok(out)
}

/// One cleaning of in-memory columns: single pass, or one pass per trajectory.
#[pyfunction]
#[pyo3(signature = (columns, params_json, iterative=false, discrete=HashMap::new(), continuous=HashMap::new(), progress=None))]
fn clean<'py>(
    py: Python<'py>,
    columns: Arrays<'py>,
    params_json: &str,
    iterative: bool,
    discrete: HashMap<String, Vec<f64>>,
    continuous: HashMap<String, (f64, f64)>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let cleaner = params(params_json)?;
    let table = columns.table(action_dims(discrete, continuous)?)?;
    let progress = sink(progress);
    let cleaning = py
        .detach(|| {
            let data = table.into_dataset()?;
            if iterative {
                cleaner.clean_iteratively(&data, progress.as_ref())
            } else {
                cleaner.clean_reporting(&data, progress.as_ref())
            }
        })
        .map_err(to_py)?;
    cleaning_dict(py, &cleaning)
}

/// `ConflictParams` from the Python layer's JSON, checked.
fn conflict_settings(params_json: &str) -> PyResult<concord::ConflictSettings> {
    let params: ConflictParams =
        serde_json::from_str(params_json).map_err(|e| input_error(format!("settings: {e}")))?;
    params.check().map_err(|e| to_py(e.into()))
}

/// The pairwise Conflict Value Algorithm: the `concord conflict --json` numbers.
#[pyfunction]
#[pyo3(signature = (columns, params_json, progress=None))]
fn pairwise_conflicts<'py>(
    py: Python<'py>,
    columns: Arrays<'py>,
    params_json: &str,
    progress: Option<Py<PyAny>>,
) -> PyResult<String> {
    let settings = conflict_settings(params_json)?;
    let table = columns.table(Vec::new())?;
    let progress = sink(progress);
    py.detach(|| {
        let data = table.into_dataset()?;
        let report = concord::find_pairwise_conflicts(&data, &settings, progress.as_ref())?;
        let episodes = concord::find_episode_conflicts(&data)?;
        Ok(concord::schema::Conflicts::new(&report, &episodes).to_json())
    })
    .map_err(to_py)
}

/// A plane that shows the conflicts of wide states (`concord::conflict_plane`), over the
/// pairwise conflicts of `params_json` (`ConflictParams`): each axis' weights and every
/// row's coordinates.
#[pyfunction]
#[pyo3(signature = (columns, params_json, progress=None))]
fn conflict_plane<'py>(
    py: Python<'py>,
    columns: Arrays<'py>,
    params_json: &str,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let settings = conflict_settings(params_json)?;
    let table = columns.table(Vec::new())?;
    let progress = sink(progress);
    let (data, plane, (across, along)) = py
        .detach(|| {
            let data = table.into_dataset()?;
            let report = concord::find_pairwise_conflicts(&data, &settings, progress.as_ref())?;
            let plane = concord::conflict_plane(&data, &report)?;
            let coordinates = plane.project(&data)?;
            Ok((data, plane, coordinates))
        })
        .map_err(to_py)?;
    let out = PyDict::new(py);
    out.set_item("row", row_ids(py, &data))?;
    out.set_item("state_names", data.state_names().to_vec())?;
    out.set_item("across_weights", plane.across.clone())?;
    out.set_item("along_weights", plane.along.clone())?;
    out.set_item("across", PyArray1::from_vec(py, across))?;
    out.set_item("along", PyArray1::from_vec(py, along))?;
    Ok(out)
}

/// An interactive session: one pass over the aggregate after every added episode.
#[pyclass(module = "concord._concord")]
struct Session {
    session: concord::Session,
    action_dims: Vec<(String, ActionDim)>,
    /// Fixed by the first episode, so every episode shares one action space.
    space: Option<ActionSpace>,
}

#[pymethods]
impl Session {
    #[new]
    #[pyo3(signature = (params_json, discrete=HashMap::new(), continuous=HashMap::new()))]
    fn new(
        params_json: &str,
        discrete: HashMap<String, Vec<f64>>,
        continuous: HashMap<String, (f64, f64)>,
    ) -> PyResult<Self> {
        Ok(Self {
            session: params(params_json)?.session(),
            action_dims: action_dims(discrete, continuous)?,
            space: None,
        })
    }

    /// Adds one episode and corrects the whole aggregate.
    #[pyo3(signature = (columns, progress=None))]
    fn add<'py>(
        &mut self,
        py: Python<'py>,
        columns: Arrays<'py>,
        progress: Option<Py<PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let table = columns.table(self.action_dims.clone())?;
        let progress = sink(progress);
        let space = self.space.clone();
        let session = &mut self.session;
        let (pass, space) = py
            .detach(|| {
                let mut data = table.into_dataset()?;
                if let Some(space) = space {
                    data = data.to_builder().action_space(space).build()?;
                }
                let space = data.action_space().clone();
                Ok::<_, concord::Error>((session.add_trajectory(&data, progress.as_ref())?, space))
            })
            .map_err(to_py)?;
        self.space = Some(space);
        let out = cleaning_dict(py, &pass.cleaning)?;
        out.set_item("warm", pass.warm)?;
        Ok(out)
    }

    /// Rows added so far.
    #[getter]
    fn rows(&self) -> usize {
        self.session.rows()
    }
}

/// The JSON of the default settings (what `concord.clean` starts from).
#[pyfunction]
fn default_params() -> String {
    // Plain numbers and names.
    serde_json::to_string(&CleanParams::default()).expect("parameters serialise")
}

/// The package's native module.
#[pymodule]
fn _concord(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("InputError", m.py().get_type::<InputError>())?;
    m.add("ConcordError", m.py().get_type::<ConcordError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("REPORT_VERSION", concord::schema::REPORT_VERSION)?;
    m.add_function(wrap_pyfunction!(read, m)?)?;
    m.add_function(wrap_pyfunction!(roles, m)?)?;
    m.add_function(wrap_pyfunction!(clean, m)?)?;
    m.add_function(wrap_pyfunction!(pairwise_conflicts, m)?)?;
    m.add_function(wrap_pyfunction!(conflict_plane, m)?)?;
    m.add_function(wrap_pyfunction!(default_params, m)?)?;
    m.add_class::<Session>()?;
    Ok(())
}
