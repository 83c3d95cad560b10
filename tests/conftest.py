"""Shared fixtures: the robot model and solved plans are expensive, build them once."""

from __future__ import annotations

import pytest

from robust_centroidal.config import load_config
from robust_centroidal.robot import load_robot


@pytest.fixture(scope="session")
def solo12():
    return load_robot("solo12")


@pytest.fixture(scope="session")
def trot_config():
    return load_config("solo12_trot")
