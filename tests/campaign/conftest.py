"""A real local Dask cluster (two worker processes) shared by the campaign tests.

The runs are short (t_end 0.05 s, dz 0.1): a case takes milliseconds, so a test's time is
the cluster's messages and the store's files, which is what these tests are about.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from distributed import Client, LocalCluster


@pytest.fixture(scope="session")
def client() -> Iterator[object]:
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=50) as cluster, Client(cluster) as c:
        yield c
