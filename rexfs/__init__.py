"""rexfs: globally optimal grasps that resist a required external force set.

Quick use::

    import rexfs
    problem = rexfs.load_problem("configs/paper_prism3d.toml")
    result = rexfs.solve(problem)            # SearchResult: status, rho, contacts, ...
    ev = rexfs.evaluate(problem, [5, 100, 250])
"""

from ._version import __version__
from .candidates import Candidates
from .contact import ContactModel
from .errors import InputError
from .problem import GraspProblem
from .search import solve
from .search.common import evaluate
from . import wrench_set

__all__ = ["Candidates", "ContactModel", "GraspProblem", "InputError", "solve", "evaluate", "wrench_set",
           "__version__"]
