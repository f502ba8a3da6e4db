"""How rollouts become data, in one light module (the export's settings and lerobot's env config
import it without the simulators): the frame stride of a dataset rate, and the contact force
limit of a gentle episode."""

from __future__ import annotations

from egoman_robot.errors import EgomanError

# N: the largest peak robot contact force of a gentle episode: the export keeps none above it,
# evaluations count a policy episode above it as a failure (sim_eval/force_table.py's maximum goal)
DEFAULT_MAX_CONTACT_N = 150.0


def stride_for(fps: int, control_dt: float) -> int:
    """Control steps per dataset frame; the dataset rate must divide the control rate."""
    stride = 1.0 / (fps * control_dt)
    if fps <= 0 or abs(stride - round(stride)) > 1e-6 or round(stride) < 1:
        raise EgomanError(f"a dataset rate of {fps} fps must divide the task's control rate {1.0 / control_dt:g} Hz")
    return int(round(stride))
