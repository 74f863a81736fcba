"""Shared fixtures of the BMI tests."""

import pytest

from rexfs.solvers import clarabel_sdp


@pytest.fixture
def solver_status(monkeypatch):
    """``solver_status(raw, from_call=1)``: from that SDP call on, clarabel's answer is reported as
    ``raw`` (status numerical_failure), the solution itself kept -- a solver that fails or stalls."""

    def install(raw: str, from_call: int = 1):
        real = clarabel_sdp.solve_conic
        calls = []

        def fake(*args, **kwargs):
            calls.append(1)
            sol = real(*args, **kwargs)
            if len(calls) >= from_call:
                sol.status, sol.raw_status = "numerical_failure", raw
            return sol

        monkeypatch.setattr(clarabel_sdp, "solve_conic", fake)

    return install
