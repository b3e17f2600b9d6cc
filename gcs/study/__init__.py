"""Monte Carlo studies of the recovery planner (issue 14): specs, runs on Dask, results and their report."""
