"""rexfs: globally optimal grasps that resist a required external force set.

Quick use::

    import rexfs
    problem = rexfs.load_problem("configs/paper_prism3d.toml")
    result = rexfs.solve(problem)            # SearchResult: status, rho, contacts, ...
    ev = rexfs.evaluate(problem, [5, 100, 250])
"""

__version__ = "0.1.0"

from .candidates import Candidates  # noqa: E402
from .contact import ContactModel  # noqa: E402
from .errors import InputError  # noqa: E402
from .problem import GraspProblem  # noqa: E402
from .search import solve  # noqa: E402
from .search.common import evaluate  # noqa: E402
from . import wrench_set  # noqa: E402

__all__ = ["Candidates", "ContactModel", "GraspProblem", "InputError", "solve", "evaluate", "wrench_set",
           "__version__"]
