"""Solver back ends: direct sparse Clarabel, and Clarabel/CVXOPT/SCS through cvxpy."""
