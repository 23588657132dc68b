"""`exohil campaign`: many seeded lockstep runs from one TOML file, on local processes or Dask.

spec.py reads and checks the file and generates the cases (each an `exohil run` argument
list); case.py runs a batch of cases in a worker and makes each summary one flat row;
executors.py sends the batches to a local process pool or a Dask cluster; results.py writes
the rows (Parquet or CSV) as they come and reads them back for --resume; summary.py makes
the per-group table. docs/campaigns.md is the user's guide.
"""
