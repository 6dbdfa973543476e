"""Interfaces beyond one browser and one machine, each an optional extra of the package:

- ``opcua_server``: an OPC UA server of the live machine (extra ``opcua``, ``millforce serve --opcua``)
- ``metrics``: Prometheus metrics at ``GET /metrics`` (extra ``metrics``, ``millforce serve --metrics``)
- ``dask_tasks``: independent runs on a Dask cluster (extra ``cluster``), the mechanism of ``dask_sweep``:
  sweeps on a Dask cluster (``millforce sweep ... --scheduler ADDR``)
- ``export``: recorded runs as Parquet or CSV in one schema (extra ``parquet`` for Parquet,
  ``millforce runs export RUN --format parquet|csv``)

Each reads the live state at UI rate (or finished runs), never on the per-sample path. ``extras`` says
what each needs and turns a missing dependency into a message naming the extra to install; ``cli``
plugs the flags into the ``millforce`` command.
"""
