"""Validation of brakeblend's FMI 2.0 co-simulation FMUs with FMPy (run by scripts/test_fmu.sh).

Expects the FMUs in $BRAKEBLEND_FMU_DIR (default target/fmu, scripts/build_fmus.sh), the
native recorder target/release/fmu-native and the CLI target/release/brakeblend.

- FMPy's validate_fmu and fmutool -check on both FMUs;
- the controller FMU, run by fmpy.simulate_fmu on the sensor frames of a native run, gives
  the native commands to 1e-9;
- a Gauss-Seidel co-simulation master (FMPy's FMU2Slave, controller before plant) gives the
  native closed loop's eta_reg, E_brk and stopping distance (summary.json of `brakeblend run`
  and `brakeblend stop`) within 0.1 %, on WLTC 3b and on the SPEC 7 hard stop;
- two instances in one process are independent (interleaved stepping equals separate runs);
- bad parameters return fmi2Error with a logged message; unsupported calls too;
- the declared output dependencies equal the ones the binary shows.
"""

import ctypes
import json
import os
import pathlib
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

import fmpy
import fmpy.simulation
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2Boolean, fmi2Error, fmi2Real, fmi2True, fmi2ValueReference
from fmpy.validation import validate_fmu

ROOT = pathlib.Path(__file__).resolve().parents[2]
TARGET = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
FMU_DIR = pathlib.Path(os.environ.get("BRAKEBLEND_FMU_DIR", TARGET / "fmu"))
CONTROLLER = FMU_DIR / "brakeblend_controller.fmu"
PLANT = FMU_DIR / "brakeblend_plant.fmu"
NATIVE = TARGET / "release" / "fmu-native"
CLI = TARGET / "release" / "brakeblend"
STEP = 0.01
# Relative tolerance of the co-simulated figures against the native summary (the 0.1 %).
REL_TOL = 1e-3
# Largest difference of a replayed command from the native one, N.m.
COMMAND_TOL = 1e-9


# ----------------------------------------------------------------------------------------------
# Helpers


@pytest.fixture(scope="session")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("fmu")


@pytest.fixture(scope="session")
def unzipped(work):
    """Each FMU extracted once, with its model description."""
    out = {}
    for path in (CONTROLLER, PLANT):
        assert path.exists(), f"{path} missing: run scripts/build_fmus.sh"
        d = work / path.stem
        fmpy.extract(str(path), unzipdir=str(d))
        out[path.stem] = (str(d), fmpy.read_model_description(str(path)))
    return out


class Slave:
    """One FMU instance through FMPy's FMU2Slave, with a logger that keeps the messages."""

    def __init__(self, unzipped, name, parameters=None, start_time=0.0, initialize=True):
        self.unzipdir, self.md = unzipped[name]
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.messages = []

        def log(_env, _instance, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        self._log = log
        self.fmu = fmpy.instantiate_fmu(self.unzipdir, self.md, fmi_type="CoSimulation", logger=log)
        self.c = self.fmu.component
        self.fmu.setupExperiment(startTime=start_time)
        self.set(parameters or {})
        if initialize:
            self.initialize()

    def initialize(self):
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def set(self, values):
        for name, x in values.items():
            v = self.vars[name]
            if v.type == "Real":
                self.fmu.setReal([v.valueReference], [float(x)])
            elif v.type == "Integer":
                self.fmu.setInteger([v.valueReference], [int(x)])
            elif v.type == "Boolean":
                self.fmu.setBoolean([v.valueReference], [bool(x)])
            else:
                self.fmu.setString([v.valueReference], [str(x)])

    def get(self, name):
        v = self.vars[name]
        if v.type == "Real":
            return self.fmu.getReal([v.valueReference])[0]
        if v.type == "Integer":
            return self.fmu.getInteger([v.valueReference])[0]
        if v.type == "Boolean":
            return bool(self.fmu.getBoolean([v.valueReference])[0])
        return self.fmu.getString([v.valueReference])[0].decode()

    def outputs(self):
        return {v.name: self.get(v.name) for v in self.md.modelVariables if v.causality == "output"}

    def step(self, t, h=STEP):
        self.fmu.fmi2DoStep(self.c, t, h, fmi2True)

    def errors(self):
        return [m for s, c, m in self.messages if s == fmi2Error]

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


class Link:
    """Copies same-named variables from one instance's outputs to another's inputs, one
    ctypes call per type and direction (the master's hot loop)."""

    def __init__(self, src, dst):
        names = [v.name for v in dst.md.modelVariables if v.causality == "input" and v.name in src.vars]
        assert names, "nothing to couple"
        self.names = names
        self.parts = []
        for ty, ctype, get, put in (
            ("Real", fmi2Real, src.fmu.fmi2GetReal, dst.fmu.fmi2SetReal),
            ("Boolean", fmi2Boolean, src.fmu.fmi2GetBoolean, dst.fmu.fmi2SetBoolean),
        ):
            ns = [n for n in names if dst.vars[n].type == ty]
            assert all(src.vars[n].type == ty and src.vars[n].causality == "output" for n in ns)
            if ns:
                k = len(ns)
                self.parts.append(
                    (
                        get,
                        put,
                        src.c,
                        dst.c,
                        (fmi2ValueReference * k)(*[src.vars[n].valueReference for n in ns]),
                        (fmi2ValueReference * k)(*[dst.vars[n].valueReference for n in ns]),
                        k,
                        (ctype * k)(),
                    )
                )

    def transfer(self):
        for get, put, sc, dc, svr, dvr, k, buf in self.parts:
            get(sc, svr, k, buf)
            put(dc, dvr, k, buf)


def plant_parameters(scenario):
    if scenario == "stop":
        return {"demand": "stop"}
    return {"demand": "cycle", "cycle": scenario}


class Loop:
    """A controller and a plant FMU coupled Gauss-Seidel: at each communication point the
    controller gets the plant's outputs and steps first, the plant then steps with its new
    command (the native loop's order: the command from the frame at t applies over [t, t+h))."""

    def __init__(self, unzipped, scenario, strategy):
        self.scenario = scenario
        self.ctrl = Slave(unzipped, "brakeblend_controller", {"strategy": strategy})
        self.plant = Slave(unzipped, "brakeblend_plant", plant_parameters(scenario))
        self.sense = Link(self.plant, self.ctrl)
        self.act = Link(self.ctrl, self.plant)
        self.stopped_vr = (fmi2ValueReference * 1)(self.plant.vars["stopped"].valueReference)
        self.stopped = (fmi2Boolean * 1)()
        self.k = 0
        self.done = False

    def step(self):
        t = self.k * STEP
        self.sense.transfer()
        self.ctrl.step(t)
        self.act.transfer()
        self.plant.step(t)
        self.k += 1
        if self.scenario == "stop":
            self.plant.fmu.fmi2GetBoolean(self.plant.c, self.stopped_vr, 1, self.stopped)
            self.done = bool(self.stopped[0])

    def run(self, n_steps):
        while self.k < n_steps and not self.done:
            self.step()
        return self

    def figures(self):
        g = self.plant.get
        return {
            "recovery_rate": g("recovery_rate"),
            "braking_total_kj": g("braking_total_kj"),
            "regen_battery_kj": g("regen_battery_kj"),
            "stopping_distance_m": g("stopping_distance_m"),
            "distance_m": g("distance_m"),
        }

    def free(self):
        self.ctrl.free()
        self.plant.free()


_native_cache = {}


def native_summary(work, scenario, strategy):
    """summary.json of the native CLI run (`brakeblend run` / `brakeblend stop`, defaults)."""
    key = (scenario, strategy)
    if key not in _native_cache:
        out = work / f"native-{scenario}-{strategy}"
        if scenario == "stop":
            cmd = [str(CLI), "stop", "--strategy", strategy]
        else:
            cmd = [str(CLI), "run", "--cycle", scenario, "--strategy", strategy]
        subprocess.run(cmd + ["--out", str(out), "--no-figures", "--force"], check=True, capture_output=True)
        _native_cache[key] = json.loads((out / "summary.json").read_text())
    return _native_cache[key]


def native_frames(work, scenario, strategy, seconds=None):
    """The native run's control periods (fmu-native): a structured array by column name."""
    out = work / f"frames-{scenario}-{strategy}-{seconds}.csv"
    if not out.exists():
        cmd = [str(NATIVE), "frames", "--scenario", scenario, "--strategy", strategy, "--out", str(out)]
        if seconds is not None:
            cmd += ["--seconds", str(seconds)]
        subprocess.run(cmd, check=True, capture_output=True)
    return np.genfromtxt(out, delimiter=",", names=True, dtype=np.float64)


@pytest.fixture
def linear_time_input_events(monkeypatch):
    """Two speed-ups of FMPy 0.3.32's input signals, the same values: its Input.nextEvent
    scans the sorted event list from the start at every step (quadratic in the number of
    input changes: a discrete input that changes every 10 ms over WLTC's 1800 s takes
    hours), replaced by the same search by bisection (the first event after `time` and not
    close to it); and its time column is a strided view of the structured array, which
    numpy's searchsorted copies at every call, made contiguous once."""
    import bisect
    from math import isclose

    def next_event(self, time):
        if self.t is None:
            return float("Inf")
        events = self.t_events
        i = bisect.bisect_right(events, time)
        while i < len(events) and isclose(events[i], time):
            i += 1
        return events[i] if i < len(events) else float("Inf")

    original_init = fmpy.simulation.Input.__init__

    def init(self, *args, **kwargs):
        original_init(self, *args, **kwargs)
        if self.t is not None:
            self.t = np.ascontiguousarray(self.t)

    monkeypatch.setattr(fmpy.simulation.Input, "nextEvent", next_event)
    monkeypatch.setattr(fmpy.simulation.Input, "__init__", init)


def rel(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


# ----------------------------------------------------------------------------------------------
# Conformance


@pytest.mark.parametrize("fmu", [CONTROLLER, PLANT], ids=lambda p: p.stem)
def test_fmpy_validate_fmu_finds_no_problem(fmu):
    assert validate_fmu(str(fmu)) == []


@pytest.mark.parametrize("fmu", [CONTROLLER, PLANT], ids=lambda p: p.stem)
def test_fmutool_check_finds_no_error(fmu):
    # fmutool exits 0 even when it finds errors: its report is what counts.
    # The environment's own fmutool (fmu/.venv), else one on PATH.
    own = pathlib.Path(sys.executable).parent / "fmutool"
    fmutool = str(own) if own.exists() else shutil.which("fmutool")
    assert fmutool, "fmutool not found (pip install fmu-manipulation-toolbox)"
    r = subprocess.run([fmutool, "-input", str(fmu), "-check"], capture_output=True, text=True)
    report = r.stdout + r.stderr
    assert r.returncode == 0, report
    assert "compliant with FMI-2.0" in report, report
    assert "No semantic error" in report, report
    assert "ERROR" not in report, report


def test_the_archives_hold_the_renamed_binary_the_description_and_the_documentation():
    import zipfile

    for fmu in (CONTROLLER, PLANT):
        names = set(zipfile.ZipFile(fmu).namelist())
        assert {"modelDescription.xml", f"binaries/linux64/{fmu.stem}.so", "documentation/index.html"} <= names
        md = fmpy.read_model_description(str(fmu))
        assert md.coSimulation.modelIdentifier == fmu.stem
        assert md.modelExchange is None


def test_every_fmi2_cosimulation_function_is_exported(unzipped):
    lib = ctypes.CDLL(str(pathlib.Path(unzipped["brakeblend_plant"][0]) / "binaries/linux64/brakeblend_plant.so"))
    functions = """GetTypesPlatform GetVersion SetDebugLogging Instantiate FreeInstance SetupExperiment
        EnterInitializationMode ExitInitializationMode Terminate Reset GetReal GetInteger GetBoolean
        GetString SetReal SetInteger SetBoolean SetString GetFMUstate SetFMUstate FreeFMUstate
        SerializedFMUstateSize SerializeFMUstate DeSerializeFMUstate GetDirectionalDerivative
        SetRealInputDerivatives GetRealOutputDerivatives DoStep CancelStep GetStatus GetRealStatus
        GetIntegerStatus GetBooleanStatus GetStringStatus""".split()
    for f in functions:
        assert hasattr(lib, "fmi2" + f), f
    lib.fmi2GetVersion.restype = ctypes.c_char_p
    lib.fmi2GetTypesPlatform.restype = ctypes.c_char_p
    assert lib.fmi2GetVersion() == b"2.0"
    assert lib.fmi2GetTypesPlatform() == b"default"


# ----------------------------------------------------------------------------------------------
# The controller on recorded data


@pytest.mark.parametrize(
    "scenario,strategy,seconds",
    [
        ("wltc3b", "series", None),
        ("wltc3b", "nmpc", 120),
        ("stop", "friction", None),
        ("stop", "parallel", None),
        ("stop", "series", None),
        ("stop", "nmpc", None),
        ("stop", "nmpc-actuators", None),
        ("stop", "nmpc-bbw", None),
    ],
)
def test_simulate_fmu_replays_the_native_commands(work, scenario, strategy, seconds, linear_time_input_events):
    rows = native_frames(work, scenario, strategy, seconds)
    md = fmpy.read_model_description(str(CONTROLLER))
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    dtype = [("time", np.float64)] + [(v.name, np.bool_ if v.type == "Boolean" else np.float64) for v in inputs]
    signals = np.zeros(len(rows), dtype=dtype)
    signals["time"] = rows["time_s"]
    for v in inputs:
        signals[v.name] = rows[v.name] != 0 if v.type == "Boolean" else rows[v.name]
    commands = ["motor_torque_cmd_nm", "friction_front_cmd_nm", "friction_rear_cmd_nm", "motor_brake_cmd_nm"]
    flags = ["rear_by_wire", "degraded"]
    result = fmpy.simulate_fmu(
        str(CONTROLLER),
        start_time=0.0,
        stop_time=float(rows["time_s"][-1]) + STEP,
        output_interval=STEP,
        start_values={"strategy": strategy},
        input=signals,
        output=commands + flags + ["fallbacks"],
    )
    # The command computed from the frame at t_k is read at t_k + h.
    assert len(result) == len(rows) + 1
    assert np.allclose(result["time"][1:], rows["time_s"] + STEP, rtol=0, atol=1e-9)
    out = result[1:]
    for name in commands:
        diff = np.max(np.abs(out[name] - rows[name]))
        assert diff <= COMMAND_TOL, f"{name}: replayed command differs from the native one by {diff} N.m"
    for name in flags:
        assert np.array_equal(out[name].astype(bool), rows[name] != 0), name
    assert np.array_equal(out["fallbacks"], rows["fallbacks"])
    # The run braked, regenerated (or, for friction, did not) and moved the commands.
    braking = rows["demand_nm"] > 0
    assert braking.any() and np.max(rows["friction_front_cmd_nm"]) > 0
    assert (np.min(rows["motor_torque_cmd_nm"][braking]) < -1.0) == (strategy != "friction")


# ----------------------------------------------------------------------------------------------
# The closed loop in co-simulation


@pytest.mark.parametrize(
    "scenario,strategy",
    [("wltc3b", "series"), ("stop", "series"), ("stop", "nmpc"), ("stop", "nmpc-bbw")],
)
def test_cosimulation_reproduces_the_native_closed_loop(work, unzipped, scenario, strategy):
    native = native_summary(work, scenario, strategy)
    n = round(native["duration_s"] / STEP)
    t0 = time.perf_counter()
    loop = Loop(unzipped, scenario, strategy).run(n if scenario != "stop" else 10**6)
    wall = time.perf_counter() - t0
    got = loop.figures()
    assert loop.ctrl.errors() == [] and loop.plant.errors() == []
    loop.free()
    assert loop.k == n, f"{loop.k} communication steps, the native run had {n} control periods"
    pairs = [
        ("recovery_rate", native["recovery_rate"]),
        ("braking_total_kj", native["energy_kj"]["braking_total"]),
        ("regen_battery_kj", native["energy_kj"]["regen_battery"]),
        ("distance_m", 1000 * native["distance_km"]),
    ]
    if scenario == "stop":
        assert native["stop"]["stopped"]
        pairs.append(("stopping_distance_m", native["stop"]["stopping_distance_m"]))
    report = ", ".join(f"{k} {got[k]:.9g} vs {x:.9g} (rel {rel(got[k], x):.1e})" for k, x in pairs)
    print(f"\n{scenario} {strategy}: {n} steps in {wall:.1f} s: {report}")
    for k, x in pairs:
        assert rel(got[k], x) <= REL_TOL, report
    assert got["recovery_rate"] > 0.1  # it regenerated (0 for friction)


def test_two_instances_in_one_process_are_independent(unzipped):
    """Two closed loops (two controllers, two plants: different strategies and demands)
    stepped in turn give, step by step, what each gives alone."""
    cases = [("wltc3b", "series", 3000), ("stop", "nmpc", 10**6)]

    def trace(loop, n):
        rows = []
        while loop.k < n and not loop.done:
            loop.step()
            rows.append(tuple(loop.figures().values()) + (loop.ctrl.get("motor_torque_cmd_nm"),))
        return rows

    alone = []
    for scenario, strategy, n in cases:
        loop = Loop(unzipped, scenario, strategy)
        alone.append(trace(loop, n))
        loop.free()
    loops = [Loop(unzipped, s, k) for s, k, _ in cases]
    together = [[], []]
    while any(lp.k < n and not lp.done for lp, (_, _, n) in zip(loops, cases)):
        for i, (lp, (_, _, n)) in enumerate(zip(loops, cases)):
            if lp.k < n and not lp.done:
                lp.step()
                together[i].append(tuple(lp.figures().values()) + (lp.ctrl.get("motor_torque_cmd_nm"),))
    for lp in loops:
        lp.free()
    assert together == alone
    assert alone[0] != alone[1][: len(alone[0])]


# ----------------------------------------------------------------------------------------------
# Errors


def test_a_negative_mass_in_the_vehicle_file_is_an_fmi2_error_with_a_logged_message(unzipped, work):
    car = work / "negative_mass.toml"
    car.write_text("[body]\nmass_kg = -1500.0\n")
    for name in ("brakeblend_controller", "brakeblend_plant"):
        s = Slave(unzipped, name, {"vehicle_file": str(car)}, initialize=False)
        s.fmu.enterInitializationMode()
        with pytest.raises(FMICallException) as e:
            s.fmu.exitInitializationMode()
        assert e.value.status == fmi2Error
        errors = s.errors()
        assert len(errors) == 1 and "mass_kg" in errors[0] and "negative_mass.toml" in errors[0], errors
        # The instance is in the error state: no step, but it can be reset and used again.
        with pytest.raises(FMICallException):
            s.step(0.0)
        s.fmu.reset()
        s.fmu.setupExperiment(startTime=0.0)
        s.initialize()
        s.step(0.0)
        s.free()


@pytest.mark.parametrize(
    "name,parameters,words",
    [
        ("brakeblend_controller", {"strategy": "abs"}, ["strategy", "abs", "nmpc-bbw"]),
        ("brakeblend_controller", {"control_period_s": -0.01}, ["control_period_s"]),
        ("brakeblend_controller", {"road": 7}, ["road = 7"]),
        ("brakeblend_controller", {"strategy": "nmpc", "nmpc_horizon": 0}, ["horizon"]),
        ("brakeblend_controller", {"vehicle_file": "/nonexistent/car.toml"}, ["/nonexistent/car.toml"]),
        ("brakeblend_plant", {"demand": "pedal"}, ["demand", "pedal"]),
        ("brakeblend_plant", {"cycle": "nocycle"}, ["nocycle"]),
        ("brakeblend_plant", {"demand": "stop", "stop_intensity": 3.0}, ["intensity"]),
        ("brakeblend_plant", {"plant_step_s": 0.0}, ["plant step"]),
        ("brakeblend_plant", {"control_period_s": 0.0105}, ["multiple"]),
    ],
)
def test_a_bad_parameter_is_an_fmi2_error_with_a_logged_message(unzipped, name, parameters, words):
    s = Slave(unzipped, name, parameters, initialize=False)
    s.fmu.enterInitializationMode()
    with pytest.raises(FMICallException) as e:
        s.fmu.exitInitializationMode()
    assert e.value.status == fmi2Error
    errors = s.errors()
    assert len(errors) == 1 and all(w in errors[0] for w in words), errors
    s.fmu.freeInstance()


def test_misuse_is_an_fmi2_error_with_a_logged_message(unzipped):
    s = Slave(unzipped, "brakeblend_plant")
    cases = [
        (lambda: s.fmu.setReal([s.vars["v_mps"].valueReference], [3.0]), "is an output"),
        (lambda: s.fmu.setReal([s.vars["soc0"].valueReference], [0.5]), "fixed parameter"),
        (lambda: s.fmu.setReal([9999], [1.0]), "unknown value reference 9999"),
        (lambda: s.fmu.getReal([s.vars["stopped"].valueReference]), "not Real"),
        (lambda: s.step(0.0, 0.0105), "not a whole multiple of plant_step_s"),
        (lambda: s.fmu.getFMUstate(), "canGetAndSetFMUstate is false"),
        (lambda: s.fmu.getDirectionalDerivative([1], [2], [1.0]), "providesDirectionalDerivative is false"),
        (lambda: s.fmu.fmi2CancelStep(s.c), "synchronous"),
    ]
    for call, words in cases:
        before = len(s.errors())
        with pytest.raises(FMICallException):
            call()
        new = s.errors()[before:]
        assert len(new) == 1 and words in new[0], (words, new)
    s.fmu.freeInstance()
    # A GUID of another build is refused at fmi2Instantiate, with the reason logged.
    unzipdir, md = unzipped["brakeblend_controller"]
    md_other = fmpy.read_model_description(str(CONTROLLER))
    md_other.guid = "{00000000-0000-0000-0000-000000000000}"
    messages = []
    with pytest.raises(Exception):
        fmpy.instantiate_fmu(unzipdir, md_other, logger=lambda *a: messages.append(a[4].decode()))
    assert any("GUID {00000000-0000-0000-0000-000000000000}" in m for m in messages), messages


# ----------------------------------------------------------------------------------------------
# Output dependencies (FMPy does not check them)


def observed_dependencies(unzipped, name, parameters):
    """For each output, the inputs whose change between two communication points changes it
    at once: each input in turn is moved far from its value and the outputs read back."""
    s = Slave(unzipped, name, parameters)
    for k in range(30):
        s.step(k * STEP)
    inputs = [v for v in s.md.modelVariables if v.causality == "input"]
    outputs = [v for v in s.md.modelVariables if v.causality == "output"]
    base = {v.name: s.get(v.name) for v in outputs}
    found = {v.name: set() for v in outputs}
    for u in inputs:
        old = s.get(u.name)
        new = {"Real": old + 37.0 if old >= 0 else old - 37.0, "Integer": 2 if old != 2 else 3, "Boolean": not old}[u.type]
        s.set({u.name: new})
        for v in outputs:
            if s.get(v.name) != base[v.name]:
                found[v.name].add(u.name)
        s.set({u.name: old})
    s.free()
    return found


@pytest.mark.parametrize(
    "name,parameters",
    [
        ("brakeblend_controller", {"strategy": "series"}),
        ("brakeblend_controller", {"strategy": "nmpc-bbw"}),
        ("brakeblend_plant", {"demand": "stop"}),
        ("brakeblend_plant", {"demand": "external", "v0_mps": 20.0}),
    ],
)
def test_declared_output_dependencies_are_the_binary_s(unzipped, name, parameters):
    md = unzipped[name][1]
    declared = {u.variable.name: {d.name for d in (u.dependencies or [])} for u in md.outputs}
    assert all(u.dependencies is not None for u in md.outputs), "every output declares its dependencies"
    assert set(declared) == {v.name for v in md.modelVariables if v.causality == "output"}
    assert observed_dependencies(unzipped, name, parameters) == declared


def test_outputs_follow_the_inputs_through_a_step(unzipped):
    """The sampled coupling the dependencies describe: the inputs held over a step decide the
    outputs at its end (the controller's command answers its demand, the plant's speed its
    commands)."""
    c = Slave(unzipped, "brakeblend_controller", {"strategy": "series"})
    frame = {"v_mps": 20.0, "omega_front_radps": 20 / 0.308, "omega_rear_radps": 20 / 0.308, "soc": 0.5,
             "charge_current_limit_a": 150.0, "charge_power_limit_w": 60000.0, "battery_ocv_v": 380.0,
             "slip_limit": 0.15}
    c.set(frame | {"demand_nm": 800.0})
    c.step(0.0)
    assert c.get("motor_torque_cmd_nm") < -10.0
    c.set({"demand_nm": 0.0})
    assert c.get("motor_torque_cmd_nm") < -10.0  # unchanged until the next step
    c.step(STEP)
    assert c.get("motor_torque_cmd_nm") == 0.0
    c.free()
    p = Slave(unzipped, "brakeblend_plant", {"demand": "external", "v0_mps": 20.0})
    p.set({"friction_front_cmd_nm": 1500.0})
    p.step(0.0, 0.1)
    assert p.get("v_mps") < 19.9 and p.get("friction_front_nm") > 0.0
    p.free()
