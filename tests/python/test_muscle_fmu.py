"""The muscle FMU (joint loads + the 42 gait2392 muscle ports) in fmpy: validation, and a
zero-order-hold run on the balanced walk matching the in-process `tibiafmu simulate --muscles`
to 1e-9 relative.

Run by tests/fmu/python_masters.rs, which packages the FMU, writes its input table (the FMU's
input names as the header) and the in-process reference, and sets TIBIAFMU_MUSCLE_FMU,
TIBIAFMU_MUSCLE_INPUTS, TIBIAFMU_MUSCLE_REF.
"""
import os

import numpy as np

FMU = os.environ["TIBIAFMU_MUSCLE_FMU"]
OUTPUTS = [f"anteromedial_midshaft.{q}" for q in ("axial", "shear", "principal_max", "principal_min", "shear_max")] + [
    "midshaft_posterior_medial.axial", "knee.displacement.y"]


def test_fmpy_validation_reports_no_problems_for_the_muscle_fmu():
    from fmpy.validation import validate_fmu
    problems = validate_fmu(FMU)
    assert problems == [], problems


def test_fmpy_runs_the_balanced_walk_like_the_in_process_simulation():
    from fmpy import read_model_description, simulate_fmu
    md = read_model_description(FMU, validate=True)
    names = [v.name for v in md.modelVariables if v.causality == "input"]
    assert len(names) == 12 + 3 * 42 and "muscle.soleus_r.P1.force.y" in names, len(names)
    sig = np.genfromtxt(os.environ["TIBIAFMU_MUSCLE_INPUTS"], delimiter=",", names=True, deletechars="")
    sig.dtype.names = ("time",) + sig.dtype.names[1:]
    res = simulate_fmu(FMU, start_time=0.5, stop_time=1.999, output_interval=1e-3, input=sig, output=OUTPUTS)
    ref = np.genfromtxt(os.environ["TIBIAFMU_MUSCLE_REF"], delimiter=",", names=True, deletechars="")
    assert len(res) == len(ref), (len(res), len(ref))
    for n in OUTPUTS:
        scale = np.max(np.abs(ref[n]))
        err = np.max(np.abs(res[n] - ref[n]))
        assert err <= 1e-9 * scale, f"{n}: max |difference| {err:.3e} against scale {scale:.3e}"
