"""The meshes of a subject: their run-folder names, what cleaning each needs, and raw-mesh checks.

Pure functions of the subject's ``meshes`` config and of loaded meshes; the stages
``clean-mesh``, ``attachments``, ``tori`` and the anatomical checks name meshes through them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from msk_pipeline.errors import MeshError
from msk_pipeline.io.meshes import UNIT_TO_MM
from msk_pipeline.mesh.metrics import face_components

BONES = ("humerus", "scapula", "clavicle")

#: Adult bone lengths (largest extent of the mesh), mm: wide bands around adult means, e.g. the
#: maximum humerus length 307 +- 21 mm (Akman, Karakas & Bozkir 2006, Turk J Med Sci 36:81-85);
#: the scapula's largest extent (superior angle or acromion to inferior angle) and the clavicle
#: length of adults lie well inside theirs (BodyParts3D: 183 and 153 mm, docs/own_subject.md).
BONE_LENGTH_MM = {"humerus": (200.0, 400.0), "scapula": (100.0, 250.0), "clavicle": (100.0, 200.0)}
#: A bone this many times shorter or longer than its range is taken for a unit slip (smaller
#: slips are left to the checks of the later stages; test meshes are up to ~15 times small).
UNIT_SLIP_FACTOR = 20.0
#: A second body with at least this share of the largest one's area: two bones in one file.
SECOND_BODY_SHARE = 0.5
_UNIT_WORDS = {"mm": "millimetres", "cm": "centimetres", "m": "metres"}


def mesh_name(name: str) -> str:
    """Run-folder name of a cleaned mesh."""
    return f"meshes/{name}.ply"


def footprint_mesh(part: str, end: str) -> str:
    """Name of the footprint mesh of one end ('origin' or 'insertion') of a part."""
    return f"{part}_{end}_footprint"


def mesh_jobs(meshes) -> list[dict]:
    """What to clean: ``[{name, file, kind, closed, edge_mm, unit}]`` for a ``MeshSubjectConfig``.

    ``kind`` is bone, muscle or footprint; footprints are open surfaces.
    """
    opts = meshes.clean
    edge = {"bone": opts.bone_edge_mm, "muscle": opts.muscle_edge_mm, "footprint": opts.footprint_edge_mm}
    jobs = []
    for name, _, file in meshes.mesh_files():
        kind = "bone" if name in BONES else "footprint" if name.endswith("_footprint") else "muscle"
        jobs.append({"name": name, "file": file, "kind": kind, "closed": kind != "footprint", "edge_mm": edge[kind],
                     "unit": meshes.unit_of(name)})
    return jobs


def job_field(job: dict) -> str:
    """The subject-file field that names a job's mesh."""
    if job["kind"] == "bone":
        return f"meshes.{job['name']}"
    if job["kind"] == "muscle":
        return f"meshes.parts.{job['name']}.mesh"
    part, end, _ = job["name"].rsplit("_", 2)
    return f"meshes.parts.{part}.{end}.footprint"


def looks_like_unit(size_mm: float, bone: str, unit: str) -> str | None:
    """The file unit that puts a bone of largest extent ``size_mm`` (read in ``unit``) into its adult range."""
    lo, hi = BONE_LENGTH_MM[bone]
    fits = [u for u in UNIT_TO_MM if lo <= size_mm / UNIT_TO_MM[unit] * UNIT_TO_MM[u] <= hi]
    return fits[0] if fits else None


def check_bone_size(size_mm: float, bone: str, unit: str, file: str) -> None:
    """Refuse a bone far outside its adult length (:data:`BONE_LENGTH_MM`), naming the unit that fits."""
    lo, hi = BONE_LENGTH_MM[bone]
    if lo / UNIT_SLIP_FACTOR <= size_mm <= hi * UNIT_SLIP_FACTOR:
        return
    fits = looks_like_unit(size_mm, bone, unit)
    hint = f"is the file in {_UNIT_WORDS[fits]}? Set meshes.unit: {fits}" if fits else "check the scale of the file"
    raise MeshError(f"{bone} is {size_mm:.3g} mm long, expected {lo:g}-{hi:g} mm: {hint} (meshes.unit is {unit})",
                    file=file, field=f"mesh {bone}")


def check_raw_mesh(raw, job: dict, unit: str, file: str) -> None:
    """Refuse a raw mesh whose size betrays a unit slip, or a bone file that holds two bones.

    A bone far outside its adult length (:data:`BONE_LENGTH_MM`) names the unit
    that would bring it into range; any mesh smaller than two target edges is
    refused too (it would be cleaned into nothing).
    """
    size = float(np.ptp(np.asarray(raw.vertices), axis=0).max())
    where = dict(file=file, field=f"mesh {job['name']}")
    if job["kind"] == "bone":
        check_bone_size(size, job["name"], unit, file)
        areas = np.sort(np.bincount(face_components(raw), weights=raw.area_faces))[::-1]
        if len(areas) > 1 and areas[1] >= SECOND_BODY_SHARE * areas[0]:
            raise MeshError(f"holds {int((areas >= SECOND_BODY_SHARE * areas[0]).sum())} separate surfaces of "
                            f"similar size ({areas[0]:.0f} and {areas[1]:.0f} mm2); expected one {job['name']}: "
                            "are two meshes in one file?", **where)
    elif size < 2 * job["edge_mm"]:
        raise MeshError(f"is {size:.3g} mm across, smaller than two edges of clean.{job['kind']}_edge_mm "
                        f"({job['edge_mm']:g} mm): check meshes.unit (it is {unit})", **where)


#: Most processes :func:`clean_all` cleans in (this one and up to MAX_WORKERS - 1 workers), and the
#: fewest faces (summed over the meshes) worth starting workers for (a worker takes about a second
#: to import the mesh libraries).
MAX_WORKERS = 4
PARALLEL_FACES = 200_000
#: Peak resident memory of a process cleaning a raw mesh of n faces: about WORKER_MB + n * MB_PER_FACE
#: (measured in a fresh process: 201 MB for 37 k faces, 311 MB for 113 k, 364 MB for 152 k; 1.35 GB
#: for the 1 M faces of benchmarks/bench_clean_mesh.py), and the most that the meshes being cleaned
#: at once may be expected to take together.
WORKER_MB = 190.0
MB_PER_FACE = 1.2e-3
WORKERS_BUDGET_MB = 1024.0


def worker_mb(n_faces: int) -> float:
    """Expected peak resident memory (MB) of a worker cleaning a raw mesh of ``n_faces`` faces."""
    return WORKER_MB + MB_PER_FACE * n_faces


def _clean_one(task: tuple) -> tuple:
    import gc

    from msk_pipeline.io.meshes import load_mesh
    from msk_pipeline.mesh.repair import clean_mesh

    path, unit, name, _, kwargs = task
    out = clean_mesh(load_mesh(path, unit=unit, name=name), **kwargs)
    gc.collect()
    _release_freed_memory()
    return out


def _release_freed_memory() -> None:
    """Hand memory freed by the C and C++ libraries back to the system (glibc ``malloc_trim``), so that
    a worker that cleaned a big mesh does not keep its peak for the next one; nothing elsewhere."""
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("c")
    try:
        ctypes.CDLL(name).malloc_trim(0)
    except (OSError, AttributeError, TypeError):  # pragma: no cover - not glibc
        pass


def clean_all(tasks: list[tuple], *, progress: Callable[[str, int, int], None] | None = None) -> list[tuple]:
    """``clean_mesh(load_mesh(path, unit=unit, name=name), **kwargs)`` for each task ``(path, unit,
    name, n_faces, kwargs)``, in their order.

    The meshes are independent and each cleaning is deterministic, so when they have at least
    :data:`PARALLEL_FACES` faces together they are cleaned by this process and up to
    :data:`MAX_WORKERS` - 1 worker processes (as many in all as this process may use; one worker
    fewer than processes saves the ~150 MB of imports a worker costs).  Each cleaner reads its mesh
    itself.  The workers take the largest meshes first, this process the smallest (a long C call
    here, which holds the interpreter lock, would keep the next mesh from the workers); a mesh is
    started only while the expected peaks (:func:`worker_mb`) of the meshes being cleaned stay within
    :data:`WORKERS_BUDGET_MB`, or when none is being cleaned: a 1 M-face mesh is cleaned alone.  The
    results do not depend on it.  The first failure in task order is raised, as in a loop (no mesh
    after it in task order is started once it is known).  ``progress(name, done, total)`` is called
    before each mesh (in parallel: as each result is taken, in task order).
    """
    import os
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    def tell(k: int) -> None:
        if progress is not None:
            progress(str(tasks[k][2]), k, len(tasks))

    processes = min(MAX_WORKERS, len(os.sched_getaffinity(0)), len(tasks))
    if processes < 2 or sum(t[3] for t in tasks) < PARALLEL_FACES:
        out = []
        for k, t in enumerate(tasks):
            tell(k)
            out.append(_clean_one(t))
        return out
    with ProcessPoolExecutor(processes - 1, mp_context=get_context("spawn")) as pool:
        cleaners = _Cleaners(tasks, pool, processes - 1)
        results: list = []
        try:
            cleaners.feed()
            while len(results) < len(tasks):
                here = cleaners.next_here(len(results))
                if here is not None:
                    cleaners.clean_here(here)
                while len(results) in cleaners.finished:
                    ok, value = cleaners.finished[len(results)]
                    if not ok:
                        raise value  # type: ignore[misc]
                    tell(len(results))
                    results.append(value)
            return results
        except BaseException:
            cleaners.stop()
            raise


class _Cleaners:
    """Which mesh of :func:`clean_all` is cleaned where and when: this process takes the smallest,
    the ``n_pool`` workers of ``pool`` the largest, within :data:`WORKERS_BUDGET_MB`."""

    def __init__(self, tasks: list[tuple], pool, n_pool: int):
        import threading

        self.tasks, self.pool, self.n_pool = tasks, pool, n_pool
        self.waiting = sorted(range(len(tasks)), key=lambda k: -tasks[k][3])     # largest first
        self.running: dict[int, float] = {}          # task -> expected peak MB, here or in a worker
        self.finished: dict[int, tuple[bool, object]] = {}
        self.in_pool = 0
        self.lock = threading.Condition(threading.RLock())

    def _take(self, last: bool) -> int | None:
        """With the lock: the next mesh (the smallest if ``last``) if it fits the budget."""
        if not self.waiting:
            return None
        k = self.waiting[-1 if last else 0]
        mb = worker_mb(self.tasks[k][3])
        if self.running and sum(self.running.values()) + mb > WORKERS_BUDGET_MB:
            return None
        self.waiting.remove(k)
        self.running[k] = mb
        return k

    def _settle(self, k: int, ok: bool, value: object) -> None:
        """With the lock: record a result; after a failure start nothing that comes after it."""
        self.running.pop(k)
        self.finished[k] = (ok, value)
        if not ok:
            self.waiting = [j for j in self.waiting if j < k]
        self.lock.notify_all()

    def feed(self) -> None:
        """Give the workers meshes while they have room."""
        with self.lock:
            while self.in_pool < self.n_pool and (k := self._take(last=False)) is not None:
                try:
                    future = self.pool.submit(_clean_one, self.tasks[k])
                except Exception as exc:                             # a broken pool: raised in task order
                    self._settle(k, False, exc)
                    return
                self.in_pool += 1
                future.add_done_callback(lambda f, k=k: self._done_in_pool(k, f))

    def _done_in_pool(self, k: int, future) -> None:
        with self.lock:
            self.in_pool -= 1
            error = future.exception()
            self._settle(k, error is None, future.result() if error is None else error)
        self.feed()

    def next_here(self, first_missing: int) -> int | None:
        """A mesh for this process to clean, or None after waiting for a result of the workers."""
        with self.lock:
            k = self._take(last=True)
            if k is None and first_missing not in self.finished:
                if not self.running:                                 # cannot happen: nothing to wait for
                    raise RuntimeError(f"clean_all: {self.tasks[first_missing][2]} was never cleaned")
                self.lock.wait()
            return k

    def clean_here(self, k: int) -> None:
        try:
            outcome: tuple[bool, object] = (True, _clean_one(self.tasks[k]))
        except Exception as exc:                                     # raised in task order by clean_all
            outcome = (False, exc)
        with self.lock:
            self._settle(k, *outcome)
        self.feed()

    def stop(self) -> None:
        with self.lock:
            self.waiting = []
