"""The leg variant of the FMU in fmpy (validation, interface, simulate_fmu) and libcosim
(libcosimpy): both must reproduce the in-process leg slave to 1e-9 relative.

Run by tests/fmu/python_masters.rs, which packages the leg FMU, writes an input table (shaker
sine and knee force at every step time) and the in-process reference, and sets
TIBIAFMU_LEG_FMU, TIBIAFMU_LEG_INPUTS, TIBIAFMU_LEG_REF.
"""
import os

import numpy as np
import pytest

FMU = os.environ.get("TIBIAFMU_LEG_FMU")
pytestmark = pytest.mark.skipif(FMU is None, reason="TIBIAFMU_LEG_FMU not set (run through cargo test --test fmu -- python_masters)")


def table():
    return np.genfromtxt(os.environ["TIBIAFMU_LEG_INPUTS"], delimiter=",", names=True, deletechars="")


def reference():
    return np.genfromtxt(os.environ["TIBIAFMU_LEG_REF"], delimiter=",", names=True, deletechars="")


def outputs(ref):
    return [n for n in ref.dtype.names if n != "t"]


def close(a, b, what):
    scale = np.max(np.abs(b))
    err = np.max(np.abs(a - b))
    assert scale > 0, f"{what}: reference is zero"
    assert err <= 1e-9 * scale, f"{what}: max |difference| {err:.3e} against scale {scale:.3e}"


def test_fmpy_validation_reports_no_problems():
    from fmpy.validation import validate_fmu
    problems = validate_fmu(FMU)
    assert problems == [], problems


def test_fmpy_reads_the_leg_interface():
    from fmpy import read_model_description
    md = read_model_description(FMU, validate=True)
    assert md.fmiVersion == "2.0"
    assert md.coSimulation.modelIdentifier == "tibiafmu_leg", md.coSimulation.modelIdentifier
    v = {x.name: x for x in md.modelVariables}
    for n in ["knee.force.x", "ankle.moment.z", "shaker.force"]:
        assert v[n].causality == "input", n
    for n in ["flesh.B1", "ligament.B3", "bone.B4", "support.translational_stiffness", "support.rotational_damping"]:
        assert v[n].causality == "parameter" and v[n].variability == "tunable", n
    for n in ["anteromedial_midshaft.axial", "drive_point.acceleration", "skin.acceleration"]:
        assert v[n].causality == "output", n


def test_fmpy_simulate_matches_in_process():
    from fmpy import simulate_fmu
    inp = table()
    ref = reference()
    h = inp["time"][1] - inp["time"][0]
    res = simulate_fmu(FMU, start_time=0.0, stop_time=inp["time"][-1], output_interval=h, input=inp, output=outputs(ref))
    assert len(res) == len(ref), (len(res), len(ref))
    for n in outputs(ref):
        close(res[n], ref[n], n)


def test_libcosim_runs_the_leg_fmu_and_matches_in_process():
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    inp = table()
    ref = reference()
    names = [n for n in inp.dtype.names if n != "time"]
    h = float(inp["time"][1] - inp["time"][0])
    ex = CosimExecution.from_step_size(step_size=int(round(h * 1e9)))
    slave = ex.add_local_slave(CosimLocalSlave(fmu_path=FMU, instance_name="leg"))
    refs = {v.name.decode() if isinstance(v.name, bytes) else v.name: v.reference for v in ex.slave_variables(slave)}
    manip = CosimManipulator.create_override()
    obs = CosimObserver.create_last_value()
    assert ex.add_manipulator(manip) and ex.add_observer(obs)
    in_refs = [refs[n] for n in names]
    outs = outputs(ref)
    out_refs = [refs[n] for n in outs]
    got = []
    for k in range(len(ref) - 1):
        assert manip.slave_real_values(slave, in_refs, [float(inp[n][k]) for n in names])
        assert ex.step()
        got.append(obs.last_real_values(slave, out_refs))
    got = np.array(got)
    for j, n in enumerate(outs):
        close(got[:, j], ref[n][1:], f"libcosim {n}")
