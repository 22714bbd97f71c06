"""Fixtures for the analysis tests (data builders live in analysis_testdata.py)."""
from __future__ import annotations

import pandas as pd
import pytest

from analysis_testdata import seed_tlx, seed_trials


@pytest.fixture
def trials4() -> pd.DataFrame:
    return seed_trials()


@pytest.fixture
def tlx4() -> pd.DataFrame:
    return seed_tlx()
