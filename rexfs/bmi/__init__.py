"""BMI engine: a degree-<=2 program builder (:mod:`.program`), its SDP lifting (eq. 3-7 of
Dai-Majumdar-Tedrake) and the sequential SDP of Algorithm 1 (:mod:`.sequential_sdp`)."""

from .program import Expr, Inequality, LiftedProgram, Program
from .sequential_sdp import FEASIBLE, UNKNOWN, BMIResult, solve_bmi

__all__ = ["Expr", "Inequality", "LiftedProgram", "Program", "BMIResult", "solve_bmi", "FEASIBLE", "UNKNOWN"]
