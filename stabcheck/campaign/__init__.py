"""Campaigns: thousands of validations, perturbations, map points or searches on Dask, in a resumable store.

Modules, bottom to top (each imports only the ones above it in this list, and the layers
below: :mod:`stabcheck.validation`, :mod:`stabcheck.search`, :mod:`sim`, :mod:`stabcheck.model`):

* :mod:`~stabcheck.campaign.spec` -- the spec (frozen dataclasses, strict TOML, named errors), its identity;
* :mod:`~stabcheck.campaign.cases` -- case ids and the case behind each index (any slice of a draw);
* :mod:`~stabcheck.campaign.store` -- the parquet store: atomic batches, manifest, resume, lock;
* :mod:`~stabcheck.campaign.tasks` -- the batch function a worker runs (rows of fixed columns);
* :mod:`~stabcheck.campaign.engine` -- the Dask engine (LocalCluster or a scheduler address);
* :mod:`~stabcheck.campaign.summary` -- tables and distributions of a store (no plotting).
"""
