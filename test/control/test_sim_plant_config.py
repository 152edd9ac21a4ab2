"""config/control_sim.yaml's unit model matches the simulated rig it is meant for."""
from pathlib import Path

import numpy as np
import pytest
import yaml

from tiltwing_sim import study
from tiltwing_sim.params import SimParams

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize('throttle', [0.6, 0.8, 1.0])
def test_fitted_thrust_model_predicts_the_rig(throttle):
    p = yaml.safe_load((ROOT / 'config' / 'control_sim.yaml').read_text())['/**/mode_manager']['ros__parameters']
    c = p['unit.thrust_coeffs_n']
    predicted = sum(ck * throttle ** k for k, ck in enumerate(c))
    r = study.run_rig(SimParams.from_flat({'motor_model': 'dc'}), motor_cmd=throttle)
    fx, _, fz, _, ty, _ = r.mean_wrench[0]
    assert predicted == pytest.approx(fz, rel=0.05)
    assert -ty / fz == pytest.approx(p['unit.lift_centre_m'], rel=0.1)    # T_y = -xbar F_z
    assert fx / fz == pytest.approx(p['unit.spanwise_force_per_thrust'], abs=0.05)
    assert np.isfinite(r.frequency_hz).all()
