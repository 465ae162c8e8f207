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
