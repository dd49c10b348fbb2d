"""The store: one folder that pandas opens directly, where a finished batch is whole or absent.

Layout::

    DIR/manifest.json            the spec, its identity and hash, the package version, the runs
    DIR/batches/cases-<first>-<last>.parquet   one file per finished batch (case indices first..last)
    DIR/failures/cases-<first>-<last>.json     a batch whose task raised (not a case's result)
    DIR/run.lock                 present while a ``campaign run`` writes (host, pid, start time)

``pandas.read_parquet("DIR/batches")`` is the whole table (pyarrow skips the hidden
temporary files of writes in progress).  Every file is written to a hidden temporary name
in its folder and moved into place (:func:`stabcheck.files.atomic_write`): a killed run
leaves every batch it finished and nothing else.  A batch file is named by its case
indices, so a batch computed twice (a worker killed after writing its result, recomputed
by the scheduler) replaces itself with the same rows; a case stored twice under two batch
files is reported by :meth:`Store.completed` as an error, never silently counted twice.

Resuming (:meth:`Store.open`) compares the identity hash of the spec with the manifest's;
another identity is refused with the keys that differ (:class:`StoreMismatch`).  The
count may grow (the campaign is extended); the batch size may change.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import socket
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from stabcheck import __version__
from stabcheck.campaign.spec import CampaignSpec, SpecError, parse_spec
from stabcheck.files import atomic_write, atomic_write_text, check_output_dir
from stabcheck.model.params import Design

__all__ = ["Store", "StoreError", "StoreMismatch", "StoreLocked", "MANIFEST", "BATCHES", "FAILURES", "LOCK",
           "batch_name", "differences"]

MANIFEST = "manifest.json"
BATCHES = "batches"
FAILURES = "failures"
LOCK = "run.lock"
#: the manifest's format (bumped when its keys change meaning)
FORMAT = 1


class StoreError(ValueError):
    """A store that cannot be used as asked: names the folder and the reason."""


class StoreMismatch(StoreError):
    """The spec's identity differs from the store's: the keys that differ are named."""


class StoreLocked(StoreError):
    """Another ``campaign run`` is writing into the store."""


def batch_name(first: int, last: int) -> str:
    return f"cases-{first:010d}-{last:010d}"


def differences(a: Any, b: Any, prefix: str = "") -> list[str]:
    """The dotted keys where two JSON-like values differ ('' for the top)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for key in sorted(set(a) | set(b), key=str):
            where = f"{prefix}.{key}" if prefix else str(key)
            if key not in a or key not in b:
                out.append(where)
            else:
                out += differences(a[key], b[key], where)
        return out
    return [] if a == b else [prefix or "(top)"]


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def _publish(path: Path) -> Path:
    """Readable by the group and others, like any file written without a temporary name (mkstemp makes 0600)."""
    path.chmod(0o644)
    return path


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@dataclass
class Store:
    """An open store (see the module docstring)."""

    path: Path
    manifest: dict[str, Any]

    # --- opening ----------------------------------------------------------------------------
    @classmethod
    def open(cls, path: str | Path, spec: CampaignSpec, design: Design, option: str = "--store") -> Store:
        """Create the store for ``spec``, or open it to resume; refuse a store of another identity."""
        root = check_output_dir(path, option)
        identity = spec.identity(design)
        digest = spec.identity_hash(design)
        manifest_path = root / MANIFEST
        if manifest_path.exists():
            store = cls.read(root)
            old = store.manifest
            if old.get("identity_hash") != digest:
                diff = differences(old.get("identity"), identity)
                raise StoreMismatch(f"{option} {str(path)!r} holds another campaign "
                                    f"(identity {old.get('identity_hash')}, "
                                    f"this spec {digest}); it differs in: {', '.join(diff) or 'the identity format'}; "
                                    "use a new store, or the spec the store was made with "
                                    "(python -m stabcheck campaign status DIR shows it)")
            if spec.count < int(old["count"]):
                raise StoreError(f"{option} {str(path)!r}: the store's campaign has {old['count']} cases, this spec "
                                 f"{spec.count}; a campaign can be extended, not shortened")
            old["count"] = spec.count
            old["spec"] = spec.to_dict()
            store._write_manifest()
            return store
        if root.exists() and any(p for p in root.iterdir() if not p.name.startswith(".")):
            raise StoreError(f"{option} {str(path)!r} is a folder that is not empty and holds no {MANIFEST}; "
                             "give a new or empty folder")
        root.mkdir(parents=True, exist_ok=True)
        (root / BATCHES).mkdir(exist_ok=True)
        (root / FAILURES).mkdir(exist_ok=True)
        manifest = {"format": FORMAT, "kind": spec.kind, "count": spec.count, "spec": spec.to_dict(),
                    "identity": identity, "identity_hash": digest, "package_version": __version__,
                    "design": design.to_dict(), "created": _now(), "runs": []}
        store = cls(root, manifest)
        store._write_manifest()
        return store

    @classmethod
    def read(cls, path: str | Path) -> Store:
        """Open an existing store for reading (status, summary)."""
        root = Path(path)
        manifest_path = root / MANIFEST
        if not manifest_path.is_file():
            raise StoreError(f"{str(path)!r} is not a campaign store (no {MANIFEST})")
        try:
            manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise StoreError(f"{str(path)!r}: {MANIFEST} is not valid JSON: {exc}") from None
        if manifest.get("format") != FORMAT:
            raise StoreError(f"{str(path)!r}: manifest format {manifest.get('format')!r}, this version reads {FORMAT}")
        return cls(root, manifest)

    def spec(self) -> CampaignSpec:
        """The spec recorded in the manifest."""
        try:
            return parse_spec(self.manifest["spec"])
        except SpecError as exc:
            raise StoreError(f"{str(self.path)!r}: the manifest's spec does not parse: {exc}") from None

    def _write_manifest(self) -> None:
        _publish(atomic_write_text(self.path / MANIFEST, json.dumps(self.manifest, indent=2, sort_keys=True) + "\n"))

    # --- the lock -----------------------------------------------------------------------------
    def lock(self) -> None:
        """Take the run lock; a lock of a dead process on this host is taken over."""
        lock = self.path / LOCK
        me = {"host": socket.gethostname(), "pid": os.getpid(), "started": _now()}
        for _ in range(2):
            try:
                fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    holder = json.loads(lock.read_text(encoding="utf-8"))
                except (OSError, json.JSONDecodeError):
                    holder = {}
                if holder.get("host") == me["host"] and isinstance(holder.get("pid"), int) \
                        and not _alive(holder["pid"]):
                    lock.unlink(missing_ok=True)
                    continue
                raise StoreLocked(f"--store {str(self.path)!r} is being written by another campaign run (host "
                                  f"{holder.get('host')}, pid {holder.get('pid')}, since {holder.get('started')}); "
                                  f"if no such run is alive, delete {LOCK} in the store") from None
            with os.fdopen(fd, "w") as f:
                json.dump(me, f)
            return
        raise StoreLocked(f"--store {str(self.path)!r}: could not take {LOCK}")

    def unlock(self) -> None:
        (self.path / LOCK).unlink(missing_ok=True)

    # --- writing --------------------------------------------------------------------------------
    def write_batch(self, table: pd.DataFrame) -> Path:
        """Write one finished batch (consecutive case indices) atomically; returns its file."""
        idx = table["case_index"].to_numpy()
        first, last = int(idx.min()), int(idx.max())
        if not np.array_equal(np.sort(idx), np.arange(first, last + 1)):
            raise StoreError(f"a batch holds consecutive case indices once each, got {sorted(idx.tolist())[:10]}")
        path = self.path / BATCHES / f"{batch_name(first, last)}.parquet"
        _publish(atomic_write(path, lambda tmp: table.to_parquet(tmp, index=False)))
        failure = self.path / FAILURES / f"{path.stem}.json"
        failure.unlink(missing_ok=True)
        return path

    def write_failure(self, indices: list[int], error: str) -> Path:
        """Record a batch whose task raised (it stays to do: the next run computes it again)."""
        path = self.path / FAILURES / f"{batch_name(min(indices), max(indices))}.json"
        _publish(atomic_write_text(path, json.dumps({"cases": [min(indices), max(indices)], "count": len(indices),
                                                     "error": error, "time": _now()}, indent=2) + "\n"))
        return path

    def record_run(self, entry: dict[str, Any]) -> int:
        """Append one run's record to the manifest (version, host, pid, start); returns its number."""
        runs = self.manifest.setdefault("runs", [])
        runs.append({"package_version": __version__, "host": socket.gethostname(), "pid": os.getpid(),
                     "started": _now(), "finished": None, **entry})
        self._write_manifest()
        return len(runs) - 1

    def finish_run(self, number: int, entry: dict[str, Any]) -> None:
        """Complete run ``number``'s record (a run killed before this keeps ``finished: null``)."""
        self.manifest["runs"][number].update({"finished": _now(), **entry})
        self._write_manifest()

    # --- reading --------------------------------------------------------------------------------
    def batch_files(self) -> list[Path]:
        folder = self.path / BATCHES
        return sorted(p for p in folder.glob("cases-*.parquet") if not p.name.startswith(".")) \
            if folder.is_dir() else []

    def completed(self) -> np.ndarray:
        """The sorted case indices stored (from the batch files' names: first-last, consecutive, so a
        resume of a 10^6-case store opens no file); a case in two batch files is a :class:`StoreError`."""
        ranges = []
        for p in self.batch_files():
            try:
                _, first, last = p.stem.split("-")
                ranges.append(np.arange(int(first), int(last) + 1))
            except ValueError:
                raise StoreError(f"{str(self.path)!r}: {p.name} is not a batch file of this store") from None
        idx = np.concatenate(ranges) if ranges else np.zeros(0, dtype=np.int64)
        idx.sort()
        dup = idx[1:][idx[1:] == idx[:-1]]
        if dup.size:
            raise StoreError(f"{str(self.path)!r}: cases stored twice: {', '.join(map(str, dup[:10]))}")
        return idx

    def missing(self) -> np.ndarray:
        """The case indices of the campaign not yet stored."""
        done = self.completed()
        todo = np.ones(int(self.manifest["count"]), dtype=bool)
        todo[done[done < todo.size]] = False
        return np.flatnonzero(todo)

    def failures(self) -> list[dict[str, Any]]:
        folder = self.path / FAILURES
        out = []
        for p in sorted(folder.glob("cases-*.json")) if folder.is_dir() else []:
            try:
                out.append(json.loads(p.read_text(encoding="utf-8")))
            except (OSError, json.JSONDecodeError):
                continue
        return out

    def table(self, columns: list[str] | None = None) -> pd.DataFrame:
        """Every stored row, sorted by case index (empty with no batch yet); one parquet dataset read."""
        if not self.batch_files():
            return pd.DataFrame()
        df = pd.read_parquet(self.path / BATCHES, columns=columns)
        return df.sort_values("case_index", kind="stable").reset_index(drop=True)

    def locked_by(self) -> dict[str, Any] | None:
        lock = self.path / LOCK
        if not lock.exists():
            return None
        try:
            data: dict[str, Any] = json.loads(lock.read_text(encoding="utf-8"))
            return data
        except (OSError, json.JSONDecodeError):
            return {}
