"""Direct collocation of the geodesic boundary-value problem, in CasADi, solved by IPOPT.

- :mod:`.energy`: the path energy's per-point and per-interval functions and their derivatives;
- :mod:`.constraints`: the rows of Cartesian ends and of clearance from obstacles;
- :mod:`.sparsity`: the maps from per-interval and per-check blocks into the sparse Hessian and
  Jacobian;
- :mod:`.nlp`: the NLP of one robot, metric, set of active joints and mesh, and its IPOPT solves.
"""

from .energy import QUADRATURE_EXTRA, full_configuration
from .nlp import (EXACT_GUESS_MU, IPOPT_OPTIONS, OBSTACLE_OPTIONS, CollocationNLP, CollocationSolution,
                  build_nlp, subset_nlp)

__all__ = ["QUADRATURE_EXTRA", "full_configuration", "EXACT_GUESS_MU", "IPOPT_OPTIONS", "OBSTACLE_OPTIONS",
           "CollocationNLP", "CollocationSolution", "build_nlp", "subset_nlp"]
