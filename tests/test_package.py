"""The installed package: sub-packages mapped from the top-level folders, data shipped."""

import importlib
from importlib import resources


def test_top_level_folders_are_sub_packages():
    for name in ("systems", "models", "sims", "controllers"):
        module = importlib.import_module(f"coorgrasp_drake.{name}")
        assert module.__name__ == f"coorgrasp_drake.{name}"


def test_package_data_is_installed():
    presets = resources.files("coorgrasp_drake").joinpath("controller_presets.yaml")
    assert "reference" in presets.read_text()


def test_public_api_is_exported():
    import coorgrasp_drake

    for name in coorgrasp_drake.__all__:
        assert hasattr(coorgrasp_drake, name), name


def test_the_entry_points_are_importable_from_sims():
    import coorgrasp_drake.sims as sims
    from coorgrasp_drake.sims.episode import run_episode
    from coorgrasp_drake.sims.station import MakeGraspStation

    assert sims.run_episode is run_episode and sims.MakeGraspStation is MakeGraspStation
    for name in sims.__all__:
        assert getattr(sims, name).__name__ == name, name
    from coorgrasp_drake.sims import load_scenario  # noqa: F401 - the `from` form works too
