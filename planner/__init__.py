"""The recovery planner: pure computation (numpy and scipy), no I/O.

Entry point: planner.solve.plan_recovery(problem) -> RecoveryPlan.
Several mothers: planner.fleet_solve.plan_fleet(problem) -> FleetPlan (one mother: plan_recovery's plan).
"""
