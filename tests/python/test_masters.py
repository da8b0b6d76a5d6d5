"""The packaged FMU in the masters users run: fmpy (validation + simulate_fmu) and libcosim
(libcosimpy). Both must reproduce the in-process `tibiafmu simulate` to 1e-9 relative, and
both set the Boolean parameter start_in_equilibrium.

Run by tests/fmu/python_masters.rs, which builds the FMU, writes the in-process references and
sets TIBIAFMU_FMU, TIBIAFMU_MODEL_IDENTIFIER, TIBIAFMU_LOADS, TIBIAFMU_REF_FOH, TIBIAFMU_REF_ZOH.
"""
import os

import numpy as np
import pytest

FMU = os.environ["TIBIAFMU_FMU"]
LOADS = os.environ["TIBIAFMU_LOADS"]
INPUTS = [f"{p}.{q}.{a}" for p in ("knee", "ankle") for q in ("force", "moment") for a in "xyz"]
OPENSIM = [f"{p}_{q}{a}" for p in ("knee", "ankle") for q in ("f", "m") for a in "xyz"]
# strains and port displacements depend on the state only: compared at every sample
STATE_OUTPUTS = [f"anteromedial_midshaft.{q}" for q in ("axial", "hoop", "shear", "principal_max", "principal_min", "shear_max")] + [
    f"midshaft_posterior_medial.axial", "knee.displacement.x", "knee.rotation.z"]


@pytest.fixture(autouse=True)
def fmpy_input_derivatives_for_more_than_nine_inputs(monkeypatch):
    """fmpy 0.3.32 allocates the input-derivative buffer with a fixed size of 9
    (`derivatives=(value_type * 9)()` in fmpy/simulation.py), so set_input_derivatives fails
    for our 12 inputs. Resize it to the number of inputs after fmpy builds its Input."""
    from ctypes import c_double
    from fmpy import simulation
    original = simulation.Input.__init__

    def init(self, *args, **kwargs):
        original(self, *args, **kwargs)
        self.continuous = [c._replace(derivatives=(c_double * len(c.vrs))()) for c in self.continuous]

    monkeypatch.setattr(simulation.Input, "__init__", init)


def loads(breakpoints=False):
    """The OpenSim table as fmpy input signals (columns map one to one, see README).

    With `breakpoints`, every row is given twice: fmpy then treats the rows as input events
    and, at a row's time, sets the slope of the segment that *starts* there (for a time that
    is exactly a row time fmpy's interpolation otherwise returns the slope of the segment that
    ends there, which is the wrong one for the step about to be taken). A row before the
    start is added too: at the first row fmpy would set a zero slope."""
    raw = np.loadtxt(LOADS, delimiter=",", comments="#")
    if breakpoints:
        raw = np.repeat(raw, 2, axis=0)
        before = raw[:1].copy()
        before[0, 0] -= 0.1
        raw = np.vstack([before, raw])
    dtype = [("time", np.float64)] + [(n, np.float64) for n in INPUTS]
    sig = np.zeros(raw.shape[0], dtype=dtype)
    sig["time"] = raw[:, 0]
    for i, n in enumerate(INPUTS):
        sig[n] = raw[:, 1 + i]
    return sig


def reference(path):
    ref = np.genfromtxt(path, delimiter=",", names=True, deletechars="")
    return ref


def close(a, b, what):
    scale = np.max(np.abs(b))
    err = np.max(np.abs(a - b))
    assert err <= 1e-9 * scale, f"{what}: max |difference| {err:.3e} against scale {scale:.3e}"


def test_fmpy_validation_reports_no_problems():
    from fmpy.validation import validate_fmu
    problems = validate_fmu(FMU)
    assert problems == [], problems


def test_fmpy_reads_the_interface():
    from fmpy import read_model_description
    md = read_model_description(FMU, validate=True)
    assert md.fmiVersion == "2.0"
    cs = md.coSimulation
    assert cs.modelIdentifier == os.environ["TIBIAFMU_MODEL_IDENTIFIER"], cs.modelIdentifier
    assert cs.canHandleVariableCommunicationStepSize and cs.canInterpolateInputs and cs.canGetAndSetFMUstate
    names = [v.name for v in md.modelVariables]
    for n in INPUTS + STATE_OUTPUTS + ["damping_ratio", "medial_malleolus.acceleration.x"]:
        assert n in names, n
    units = {u.name: u for u in md.unitDefinitions}
    assert units["ustrain"].baseUnit.factor == 1e-6


def test_fmpy_simulate_matches_in_process_first_order_hold():
    from fmpy import simulate_fmu
    sig = loads(breakpoints=True)
    res = simulate_fmu(FMU, start_time=0.5, stop_time=1.999, output_interval=1e-3, input=sig, set_input_derivatives=True,
                       output=STATE_OUTPUTS + ["medial_malleolus.acceleration.x"])
    ref = reference(os.environ["TIBIAFMU_REF_FOH"])
    assert len(res) == len(ref), (len(res), len(ref))
    close(res["time"], ref["t"], "time")
    for n in STATE_OUTPUTS:
        close(res[n], ref[n], n)
    # the acceleration feeds through from the inputs, which fmpy has moved to t + h with the
    # slopes it set: it matches too
    close(res["medial_malleolus.acceleration.x"], ref["medial_malleolus.acceleration.x"], "acceleration")


def test_fmpy_zero_order_hold_run_matches_too():
    from fmpy import simulate_fmu
    res = simulate_fmu(FMU, start_time=0.5, stop_time=1.999, output_interval=1e-3, input=loads(), output=STATE_OUTPUTS)
    ref = reference(os.environ["TIBIAFMU_REF_ZOH"])
    for n in STATE_OUTPUTS:
        close(res[n], ref[n], n)


def test_libcosim_runs_the_fmu_and_matches_in_process():
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    ref = reference(os.environ["TIBIAFMU_REF_ZOH"])
    raw = np.loadtxt(LOADS, delimiter=",", comments="#")
    step = 1e-3
    ex = CosimExecution.from_step_size(step_size=int(step * 1e9))
    slave = ex.add_local_slave(CosimLocalSlave(fmu_path=FMU, instance_name="tibia"))
    refs = {v.name.decode() if isinstance(v.name, bytes) else v.name: v.reference for v in ex.slave_variables(slave)}
    manip = CosimManipulator.create_override()
    obs = CosimObserver.create_last_value()
    assert ex.add_manipulator(manip) and ex.add_observer(obs)
    in_refs = [refs[n] for n in INPUTS]
    out_refs = [refs[n] for n in STATE_OUTPUTS]
    n = len(ref) - 1
    got = []
    # libcosim's clock starts at 0: sample k is the table's t = 0.5 + k h; inputs held over
    # each step (zero-order hold)
    for k in range(n):
        t = 0.5 + k * step
        u = [float(np.interp(t, raw[:, 0], raw[:, 1 + i])) for i in range(12)]
        assert manip.slave_real_values(slave, in_refs, u)
        assert ex.step()
        got.append(obs.last_real_values(slave, out_refs))
    got = np.array(got)
    for j, name in enumerate(STATE_OUTPUTS):
        close(got[:, j], ref[name][1:], f"libcosim {name}")


def equilibrium_run_fmpy(start_in_equilibrium):
    """`anteromedial_midshaft.axial` over 50 ms under a constant knee force, with fmpy setting
    the Boolean start_in_equilibrium (fmi2SetBoolean) as a start value, or leaving it false."""
    from fmpy import simulate_fmu
    sig = np.array([(0.0, -1500.0), (1.0, -1500.0)], dtype=[("time", np.float64), ("knee.force.y", np.float64)])
    start = {"start_in_equilibrium": True} if start_in_equilibrium else {}
    res = simulate_fmu(FMU, start_time=0.0, stop_time=0.05, output_interval=1e-3, input=sig, start_values=start,
                       output=["anteromedial_midshaft.axial"])
    return res["anteromedial_midshaft.axial"]


def test_start_in_equilibrium_is_a_boolean_fmpy_sets():
    from fmpy import read_model_description
    md = read_model_description(FMU, validate=True)
    v = [v for v in md.modelVariables if v.name == "start_in_equilibrium"][0]
    assert (v.type, v.causality, v.variability, v.min, v.max) == ("Boolean", "parameter", "fixed", None, None)
    assert v.start in ("false", False), v.start
    a = equilibrium_run_fmpy(True)
    assert a[0] < -10.0, a[0]
    # already at the static deflection: constant to 1e-9, no ringing
    assert np.max(np.abs(a - a[0])) <= 1e-9 * abs(a[0]), np.max(np.abs(a - a[0]))
    # false: starts at rest and rings towards it
    b = equilibrium_run_fmpy(False)
    assert abs(b[0]) < 1e-9 * abs(a[0]) and np.max(np.abs(b - a[0])) > 1e-3 * abs(a[0])


def test_libcosim_sets_the_boolean_start_in_equilibrium():
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    ex = CosimExecution.from_step_size(step_size=int(1e-3 * 1e9))
    slave = ex.add_local_slave(CosimLocalSlave(fmu_path=FMU, instance_name="equilibrium"))
    refs = {v.name.decode() if isinstance(v.name, bytes) else v.name: v.reference for v in ex.slave_variables(slave)}
    assert ex.boolean_initial_value(slave, refs["start_in_equilibrium"], True)
    assert ex.real_initial_value(slave, refs["knee.force.y"], -1500.0)
    obs = CosimObserver.create_last_value()
    assert ex.add_observer(obs)
    got = []
    for _ in range(50):
        assert ex.step()
        got.append(obs.last_real_values(slave, [refs["anteromedial_midshaft.axial"]])[0])
    got = np.array(got)
    assert got[0] < -10.0, got[0]
    assert np.max(np.abs(got - got[0])) <= 1e-9 * abs(got[0]), np.max(np.abs(got - got[0]))
