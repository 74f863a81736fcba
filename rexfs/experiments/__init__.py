"""The experiment runner: batches and sweeps on joblib or Dask, and their reports."""
