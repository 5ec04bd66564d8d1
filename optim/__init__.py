"""optim: choose the planner's path parameters with a cvxpy geometric program (``python -m optim.tune``)."""
