"""The recovery planner: pure computation (numpy and scipy), no I/O.

Entry point: planner.solve.plan_recovery(problem) -> RecoveryPlan.
"""
