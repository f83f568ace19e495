"""Speed sweeps and design studies (on Dask)."""
