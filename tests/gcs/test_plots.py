"""Plots are real PNG images of the expected size, and the distance curve is geometrically right."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from gcs.convert import plan_to_model
from gcs.plots import DISTANCE_SIZE_IN, DPI, PATHS_SIZE_IN, TIMELINE_SIZE_IN, distance_to_mother_m, write_plots
from tests.gcs.conftest import UAV1_RECOVERY_S, UAV2_RECOVERY_S, hand_made_plan


def _expected_shape(size_in):
    width_in, height_in = size_in
    return round(height_in * DPI), round(width_in * DPI)


def test_write_plots_makes_three_real_images(tmp_path, plan, scenario):
    import matplotlib.image

    files = write_plots(plan_to_model(plan, scenario), tmp_path / "plots")
    assert [file.name for file in files] == ["paths.png", "timeline.png", "distance.png"]
    for file, size_in in zip(files, (PATHS_SIZE_IN, TIMELINE_SIZE_IN, DISTANCE_SIZE_IN), strict=True):
        image = matplotlib.image.imread(file)
        assert image.shape[:2] == _expected_shape(size_in), file.name
        # Something was drawn: a blank canvas is all white. Axes, text and curves darken > 1 % of it.
        drawn = (image[..., :3] < 0.8).any(axis=2).mean()
        assert 0.01 < drawn < 0.9, (file.name, drawn)


def test_plots_of_a_plan_where_nobody_is_recovered(tmp_path, scenario):
    plan = hand_made_plan()
    nobody = plan_to_model(plan, scenario).model_copy(update={"recovered": 0, "sequence": [], "objective": 0.0})
    nobody.uavs = [
        uav.model_copy(
            update={
                "recovered": False,
                "path": None,
                "recovery_time_s": None,
                "recovery_pose": None,
                "windows_s": [],
                "reason": "no window",
            }
        )
        for uav in nobody.uavs
    ]
    files = write_plots(nobody, tmp_path)
    assert all(file.stat().st_size > 1000 for file in files)


def test_distance_to_mother_is_known_in_closed_form(plan, scenario):
    model = plan_to_model(plan, scenario)
    # UAV 1 flies east 20 km ahead of the mother, who closes in at 50 m/s.
    times_s = np.array([0.0, 100.0, UAV1_RECOVERY_S])
    assert distance_to_mother_m(model, 1, times_s) == pytest.approx([20000.0, 15000.0, 0.0], abs=1e-6)
    # UAV 2 starts at (80 km, -4 km) and meets her at its recovery time.
    start_and_end = distance_to_mother_m(model, 2, np.array([0.0, UAV2_RECOVERY_S]))
    assert start_and_end == pytest.approx([np.hypot(80000.0, 4000.0), 0.0], abs=1e-6)


def test_importing_plots_does_not_load_matplotlib():
    code = "import sys, gcs.plots; print('matplotlib' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert result.stdout.strip() == "False"
