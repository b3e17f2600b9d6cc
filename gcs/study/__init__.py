"""Monte Carlo studies of the planner (`recovery study`): scenarios x methods x seeds, on one machine or a Dask
cluster, resumable, with results.csv, summary.json and their report (the contract in README.md's "Studies" section).

One job per module: spec.py reads a study spec and expands it into runs; scenarios.py builds each scenario
instance (file, generated swarm, perturbation); tasks.py plans the runs of one task into rows; batching.py groups
runs into tasks of about batch_target_s; store.py keeps the per-task results in DIR/batches/; executors.py runs
tasks serially or on Dask; runner.py drives a study; results.py writes results.csv and summary.json; report.py
and plots.py write table6.md and the plots from them.
"""
