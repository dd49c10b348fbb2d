"""A real local Dask cluster (two worker processes, as the engine makes it) shared by the campaign tests.

The runs are short (t_end 0.05 s, dz 0.1): a case takes milliseconds, so a test's time is
the cluster's messages and the store's files, which is what these tests are about.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from distributed import Client

from stabcheck.campaign.engine import local_cluster


@pytest.fixture(scope="session")
def client() -> Iterator[object]:
    with local_cluster(2) as cluster, Client(cluster) as c:  # the engine's own cluster (its worker environment)
        yield c
